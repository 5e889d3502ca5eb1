//! Offscreen rendering of the stereo cameras: colour images and true depth from MuJoCo's
//! OpenGL renderer (mujoco-rs `MjRenderer`, headless through EGL; on a machine without a GPU
//! Mesa's llvmpipe renders on the CPU).
//!
//! * **Row order**: OpenGL reads pixels bottom-up; mujoco-rs 7's `MjRenderer` already flips them,
//!   so every image here is row-major **top-down** (row 0 is the top of the picture, column 0
//!   its left), RGB 3 bytes per pixel. A test pins this.
//! * **Depth** is the distance along the camera's optical axis in metres (MuJoCo's linearised
//!   depth buffer, exact to a few µm at table distances when the model has
//!   `<quality offsamples="0"/>`); pixels that see no surface hold `f32::INFINITY`.
//! * **Camera frame** ([`RenderedView::camera_pose`]) is MuJoCo's: x right, y up, the camera
//!   looks along −z; the pinhole has square pixels and the vertical field of view `fovy_rad`.
//!
//! # Cost and reuse
//! Creating a renderer opens an EGL context and uploads the model (the first one in a process also
//! loads the driver), which costs several stereo pairs' worth of rendering into an existing
//! renderer (`benches/laser.rs` times both; figures in docs/performance.md, "Sensors"). So
//! renderers are reused: [`ViewRenderer`] keeps one and rebuilds it only when what it holds of the
//! model changes ([`gpu_fingerprint`]), and [`render_views`] keeps one `ViewRenderer` per thread
//! (thread-local). `MjRenderer` is not `Send`: a renderer lives and dies in the thread that made
//! it, which is exactly what the thread-local cache does (its GL context is freed when the thread
//! ends, or by `release_thread_renderer`). Mesa's llvmpipe renders with its own worker threads;
//! set `LP_NUM_THREADS=1` to keep rendering on the calling thread.
//!
//! # What the MJCF must provide
//! `<visual><global offwidth=".." offheight=".."/></visual>` at least the image size;
//! `<quality offsamples="0"/>` for exact depth (multisampling blends depths at edges);
//! lights with `castshadow="false"` (shadow maps cost time and darken the texture the matcher
//! needs); moderate light (`headlight` and lights with `specular="0 0 0"`) so that surfaces
//! facing the camera do not saturate to white.

use std::cell::RefCell;
use std::hash::Hasher;

use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase, MjvCamera, RendererError};
use mujoco_rs::renderer::MjRenderer;
use mujoco_rs::wrappers::mj_model::traits::ModelType;

use crate::math::{Iso3, Matrix3, UnitQuat, Vector3};

/// One rendered camera view.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderedView {
    /// The MuJoCo camera id.
    pub camera_id: usize,
    /// Colour, row-major top-down, 3 bytes (R, G, B) per pixel.
    pub rgb: Vec<u8>,
    /// Depth along the optical axis, metres, row-major top-down; `f32::INFINITY` where no
    /// surface is seen.
    pub depth_m: Vec<f32>,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Camera frame → world at render time (MuJoCo convention: x right, y up, looking along −z).
    /// The computer-vision pose (x right, y down, looking along +z) is
    /// `camera_pose * Iso3::rotation(Vector3::x() * π)`, the same half turn that
    /// `geometry::camera::mujoco_camera_frame` applies (it is its own inverse).
    pub camera_pose: Iso3,
    /// Vertical field of view, radians.
    pub fovy_rad: f64,
}

impl RenderedView {
    /// The image in grey levels (see [`to_gray`]).
    pub fn gray(&self) -> Vec<u8> {
        to_gray(&self.rgb)
    }

    /// Colour of pixel (`x` = column, `y` = row from the top), `None` outside the image.
    pub fn rgb_at(&self, x: usize, y: usize) -> Option<[u8; 3]> {
        if x >= self.width || y >= self.height {
            return None;
        }
        let i = 3 * (y * self.width + x);
        Some([self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]])
    }

    /// Depth of pixel (`x`, `y`), metres along the optical axis, `None` outside the image.
    pub fn depth_at(&self, x: usize, y: usize) -> Option<f32> {
        (x < self.width && y < self.height).then(|| self.depth_m[y * self.width + x])
    }
}

/// Why a render failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RenderError {
    /// Width or height is zero.
    #[error("image size {width}x{height}: expected both sides > 0")]
    ZeroSize {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
    },
    /// The image does not fit the model's offscreen buffer.
    #[error(
        "image {width}x{height} exceeds the model's offscreen buffer {offwidth}x{offheight}: the MJCF needs \
         <visual><global offwidth=\"{width}\" offheight=\"{height}\"/></visual> or larger"
    )]
    TooLarge {
        /// Requested width.
        width: usize,
        /// Requested height.
        height: usize,
        /// The model's `offwidth`.
        offwidth: usize,
        /// The model's `offheight`.
        offheight: usize,
    },
    /// No camera of that name.
    #[error("the model has no camera named `{0}`")]
    UnknownCamera(String),
    /// A camera id beyond the model's cameras.
    #[error("camera id {id} out of range: the model has {ncam} cameras")]
    CameraOutOfRange {
        /// The id given.
        id: usize,
        /// Cameras in the model.
        ncam: usize,
    },
    /// No OpenGL context could be opened.
    #[error(
        "offscreen rendering is unavailable: {0}. graspsim renders the stereo images through EGL; \
         install libegl1, libegl-mesa0 and libgl1-mesa-dri (Mesa's llvmpipe renders without a GPU)"
    )]
    Unavailable(String),
    /// Any other renderer failure.
    #[error("MuJoCo renderer: {0}")]
    Renderer(String),
}

impl From<RenderError> for crate::Error {
    fn from(e: RenderError) -> Self {
        crate::Error::Mujoco(e.to_string())
    }
}

/// The message of a mujoco-rs renderer error with its cause.
fn describe(e: &RendererError) -> String {
    match std::error::Error::source(e) {
        Some(source) => format!("{e}: {source}"),
        None => e.to_string(),
    }
}

/// Grey levels of an RGB image (ITU-R BT.601 luma, `(77 R + 150 G + 29 B + 128) / 256`): one
/// byte per pixel, same row order. A trailing partial pixel (length not a multiple of 3) is
/// ignored.
pub fn to_gray(rgb: &[u8]) -> Vec<u8> {
    rgb.chunks_exact(3)
        .map(|p| ((77 * u32::from(p[0]) + 150 * u32::from(p[1]) + 29 * u32::from(p[2]) + 128) >> 8) as u8)
        .collect()
}

/// Looks up a camera by name.
///
/// # Errors
/// [`RenderError::UnknownCamera`] when the model has no camera of that name.
pub fn camera_id(model: &MjModel, name: &str) -> Result<usize, RenderError> {
    model
        .name_to_id(MjtObjBase::mjOBJ_CAMERA, name)
        .ok_or_else(|| RenderError::UnknownCamera(name.to_owned()))
}

/// Feeds 32-bit words to the hasher in blocks (far fewer hasher calls than word by word).
fn hash_words(h: &mut impl Hasher, words: impl Iterator<Item = u32>) {
    let mut block = [0u8; 1024];
    let mut n = 0;
    for w in words {
        block[n..n + 4].copy_from_slice(&w.to_le_bytes());
        n += 4;
        if n == block.len() {
            h.write(&block);
            n = 0;
        }
    }
    h.write(&block[..n]);
}

/// A fingerprint of everything a renderer holds of a model: the offscreen buffer and primitive
/// quality settings, the clipping planes it linearises depth with (`znear`, `zfar`, `extent`),
/// and the mesh, texture and height-field data on the GPU. Two models with equal fingerprints
/// render correctly with the same renderer (all other state — poses, colours, materials,
/// lights — is read anew at every frame). A model freed and another one loaded at the same
/// address is told apart by content, not by address.
pub fn gpu_fingerprint(model: &MjModel) -> u64 {
    let mut h = std::hash::DefaultHasher::new();
    let vis = model.vis();
    for v in [
        vis.global.offwidth,
        vis.global.offheight,
        vis.quality.shadowsize,
        vis.quality.offsamples,
        vis.quality.numslices,
        vis.quality.numstacks,
        vis.quality.numquads,
    ] {
        h.write_i32(v);
    }
    h.write_u32(vis.map.znear.to_bits());
    h.write_u32(vis.map.zfar.to_bits());
    h.write_u64(model.stat().extent.to_bits());
    let ffi = model.ffi();
    for v in [
        ffi.ngeom,
        ffi.nmat,
        ffi.nmesh,
        ffi.ntex,
        ffi.nhfield,
        ffi.nskin,
        ffi.nflex,
    ] {
        h.write_i64(v);
    }
    hash_words(&mut h, model.mesh_vert().iter().flatten().map(|v| v.to_bits()));
    hash_words(&mut h, model.mesh_normal().iter().flatten().map(|v| v.to_bits()));
    hash_words(
        &mut h,
        model.mesh_texcoord().iter().flatten().map(|v| v.to_bits()),
    );
    hash_words(&mut h, model.mesh_face().iter().flatten().map(|&v| v as u32));
    hash_words(&mut h, model.hfield_data().iter().map(|v| v.to_bits()));
    h.write(model.tex_data());
    h.finish()
}

struct Active {
    renderer: MjRenderer,
    fingerprint: u64,
}

/// A reusable offscreen renderer for one image size (see the module docs on cost).
///
/// The OpenGL context is made lazily at the first [`ViewRenderer::render`] and made again only
/// when the model's GPU content changes ([`gpu_fingerprint`]). Not `Send`: keep it in the
/// thread that made it.
pub struct ViewRenderer {
    width: usize,
    height: usize,
    geomgroup: [u8; 6],
    active: Option<Active>,
    contexts_created: usize,
}

impl std::fmt::Debug for ViewRenderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ViewRenderer")
            .field("width", &self.width)
            .field("height", &self.height)
            .field("geomgroup", &self.geomgroup)
            .field("contexts_created", &self.contexts_created)
            .finish()
    }
}

impl ViewRenderer {
    /// A renderer for `width × height` images (no GL context yet). Geom groups 0, 1 and 2 are
    /// drawn (MuJoCo's default), so the camera sees the scene and the robot.
    ///
    /// # Errors
    /// [`RenderError::ZeroSize`] when a side is 0.
    pub fn new(width: usize, height: usize) -> Result<Self, RenderError> {
        if width == 0 || height == 0 {
            return Err(RenderError::ZeroSize { width, height });
        }
        Ok(ViewRenderer {
            width,
            height,
            geomgroup: [1, 1, 1, 0, 0, 0],
            active: None,
            contexts_created: 0,
        })
    }

    /// Image width, pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height, pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// How many OpenGL contexts this renderer has made so far (1 after the first render while
    /// the model's GPU content stays the same).
    pub fn contexts_created(&self) -> usize {
        self.contexts_created
    }

    /// Renders the cameras `camera_ids`, in that order, for the state in `data`.
    ///
    /// `data` must hold current kinematics (`mj_forward` after the last change of `qpos`); it is
    /// taken mutably because MuJoCo's scene update works in its scratch stack (the simulation
    /// state is not changed).
    ///
    /// # Errors
    /// A camera id out of range, an image larger than the model's offscreen buffer, no EGL
    /// ([`RenderError::Unavailable`], naming the packages to install), or a renderer failure.
    pub fn render<M: ModelType>(
        &mut self,
        data: &mut MjData<M>,
        camera_ids: &[usize],
    ) -> Result<Vec<RenderedView>, RenderError> {
        let model = data.model();
        let ncam = model.ncam() as usize;
        if let Some(&id) = camera_ids.iter().find(|&&id| id >= ncam) {
            return Err(RenderError::CameraOutOfRange { id, ncam });
        }
        let global = &model.vis().global;
        let (offwidth, offheight) = (global.offwidth.max(0) as usize, global.offheight.max(0) as usize);
        if self.width > offwidth || self.height > offheight {
            return Err(RenderError::TooLarge {
                width: self.width,
                height: self.height,
                offwidth,
                offheight,
            });
        }
        let far = f64::from(model.vis().map.zfar) * model.stat().extent;
        let fovy: Vec<f64> = camera_ids
            .iter()
            .map(|&id| model.cam_fovy()[id].to_radians())
            .collect();
        let fingerprint = gpu_fingerprint(model);
        if self.active.as_ref().is_none_or(|a| a.fingerprint != fingerprint) {
            // Free the old context before making the new one.
            self.active = None;
            let renderer = MjRenderer::builder()
                .width(self.width as u32)
                .height(self.height as u32)
                .rgb(true)
                .depth(true)
                .build(model)
                .map_err(|e| match e {
                    RendererError::GlutinError(_) => RenderError::Unavailable(describe(&e)),
                    other => RenderError::Renderer(describe(&other)),
                })?;
            self.contexts_created += 1;
            self.active = Some(Active {
                renderer,
                fingerprint,
            });
        }
        let Some(active) = self.active.as_mut() else {
            return Err(RenderError::Renderer("no renderer after creating one".into()));
        };
        let renderer = &mut active.renderer;
        renderer.opts_mut().geomgroup = self.geomgroup;
        // Depths at the far clipping plane are background.
        let background = (far * (1.0 - 1e-4)) as f32;
        let mut views = Vec::with_capacity(camera_ids.len());
        for (&id, &fovy_rad) in camera_ids.iter().zip(&fovy) {
            renderer.set_camera(MjvCamera::new_fixed(id));
            renderer
                .sync_data(data)
                .map_err(|e| RenderError::Renderer(describe(&e)))?;
            renderer
                .render()
                .map_err(|e| RenderError::Renderer(describe(&e)))?;
            let rgb = renderer.rgb_flat().map(<[u8]>::to_vec).unwrap_or_default();
            let depth_m: Vec<f32> = renderer
                .depth_flat()
                .map(|d| {
                    d.iter()
                        .map(|&z| if z >= background { f32::INFINITY } else { z })
                        .collect()
                })
                .unwrap_or_default();
            if rgb.len() != 3 * self.width * self.height || depth_m.len() != self.width * self.height {
                return Err(RenderError::Renderer(
                    "the renderer returned images of another size".into(),
                ));
            }
            let camera_pose = camera_pose(data.cam_xpos()[id], data.cam_xmat()[id]);
            views.push(RenderedView {
                camera_id: id,
                rgb,
                depth_m,
                width: self.width,
                height: self.height,
                camera_pose,
                fovy_rad,
            });
        }
        Ok(views)
    }

    /// [`ViewRenderer::render`] with cameras given by name.
    ///
    /// # Errors
    /// As [`ViewRenderer::render`], and [`RenderError::UnknownCamera`] for a name the model lacks.
    pub fn render_named<M: ModelType>(
        &mut self,
        data: &mut MjData<M>,
        cameras: &[&str],
    ) -> Result<Vec<RenderedView>, RenderError> {
        let ids = cameras
            .iter()
            .map(|name| camera_id(data.model(), name))
            .collect::<Result<Vec<_>, _>>()?;
        self.render(data, &ids)
    }
}

/// The camera frame → world from MuJoCo's `cam_xpos` and row-major `cam_xmat`.
fn camera_pose(pos: [f64; 3], xmat: [f64; 9]) -> Iso3 {
    let r = nalgebra::Rotation3::from_matrix(&Matrix3::from_row_slice(&xmat));
    Iso3::from_parts(
        Vector3::new(pos[0], pos[1], pos[2]).into(),
        UnitQuat::from_rotation_matrix(&r),
    )
}

thread_local! {
    static THREAD_RENDERER: RefCell<Option<ViewRenderer>> = const { RefCell::new(None) };
}

/// Renders the named cameras at `width × height` with this thread's cached [`ViewRenderer`]
/// (made at the first call on a thread, remade when the size or the model's GPU content changes).
/// The views come in the order of `cameras`, for example `&["stereo_left", "stereo_right"]`.
///
/// # Errors
/// As [`ViewRenderer::render_named`].
pub fn render_views<M: ModelType>(
    data: &mut MjData<M>,
    cameras: &[&str],
    width: usize,
    height: usize,
) -> Result<Vec<RenderedView>, RenderError> {
    THREAD_RENDERER.with_borrow_mut(|slot| {
        if slot
            .as_ref()
            .is_none_or(|r| r.width != width || r.height != height)
        {
            *slot = None;
            *slot = Some(ViewRenderer::new(width, height)?);
        }
        match slot.as_mut() {
            Some(renderer) => renderer.render_named(data, cameras),
            None => Err(RenderError::Renderer(
                "no thread renderer after creating one".into(),
            )),
        }
    })
}

/// OpenGL contexts made so far by this thread's cached renderer (0 when it has none); lets
/// callers and tests check that [`render_views`] reuses its context.
pub fn thread_renderer_contexts() -> usize {
    THREAD_RENDERER.with_borrow(|slot| slot.as_ref().map_or(0, ViewRenderer::contexts_created))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_uses_bt601_weights() {
        assert_eq!(
            to_gray(&[255, 255, 255, 0, 0, 0, 255, 0, 0, 0, 255, 0, 0, 0, 255]),
            vec![255, 0, 77, 149, 29]
        );
        assert_eq!(
            to_gray(&[10, 20, 30, 40]),
            vec![18],
            "a trailing partial pixel is ignored"
        );
        assert!(to_gray(&[]).is_empty());
    }

    #[test]
    fn zero_size_is_refused() {
        assert_eq!(
            ViewRenderer::new(0, 10).unwrap_err(),
            RenderError::ZeroSize { width: 0, height: 10 }
        );
    }

    #[test]
    fn camera_pose_reads_row_major_matrices() {
        // A camera looking straight down: x right = world x, y up = world y, z back = world z.
        let pose = camera_pose([1.0, 2.0, 3.0], [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        assert!((pose.translation.vector - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-12);
        // Rotation by 90° about z: camera x maps to world y.
        let pose = camera_pose([0.0; 3], [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert!((pose.rotation * Vector3::x() - Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn render_errors_read_well() {
        let e = RenderError::TooLarge {
            width: 640,
            height: 480,
            offwidth: 320,
            offheight: 240,
        };
        assert!(e.to_string().contains("offwidth=\"640\""));
        let e: crate::Error = RenderError::Unavailable("no EGL".into()).into();
        assert!(e.to_string().contains("libegl1"));
    }
}

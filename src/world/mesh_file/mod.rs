//! Objects from mesh files (`[shape] kind = "mesh"`): Wavefront OBJ with its MTL and texture
//! ([`obj`]), binary or ASCII STL ([`stl`]), ASCII or binary PLY ([`ply`]), checked ([`check`]) and placed in the object frame
//! like the primitives: the file's `up` axis turned to +z, scaled, the lowest point on the table
//! (z = 0) and the footprint's bounding box centred on the origin. Metres, object frame.

pub mod check;
mod obj;
mod ply;
mod stl;

use crate::error::{Error, Result};
use crate::math::Point3;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::{Arc, OnceLock};

/// Which axis of the mesh file points up (is turned to the object frame's +z).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum MeshUp {
    /// +z up (the default).
    #[default]
    #[serde(rename = "z")]
    Z,
    /// +y up (common in OBJ exports).
    #[serde(rename = "y")]
    Y,
    /// +x up.
    #[serde(rename = "x")]
    X,
    /// −z up.
    #[serde(rename = "-z")]
    NegZ,
    /// −y up.
    #[serde(rename = "-y")]
    NegY,
    /// −x up.
    #[serde(rename = "-x")]
    NegX,
}

impl MeshUp {
    /// `p` (file frame) turned by the proper rotation that takes this axis to +z.
    fn turn(self, [x, y, z]: [f64; 3]) -> [f64; 3] {
        match self {
            MeshUp::Z => [x, y, z],
            MeshUp::Y => [x, -z, y],
            MeshUp::X => [-z, y, x],
            MeshUp::NegZ => [x, -y, -z],
            MeshUp::NegY => [x, z, -y],
            MeshUp::NegX => [z, y, -x],
        }
    }
}

/// A mesh as a reader returns it, before the checks: positions in the file's frame and units,
/// triangles, optional texture coordinates (one per position) and the texture file named by the
/// material.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RawMesh {
    /// Vertex positions, file frame.
    pub positions: Vec<[f64; 3]>,
    /// Triangles as indices into `positions` (not yet checked).
    pub faces: Vec<[u32; 3]>,
    /// Texture coordinates (u, v) per position, or empty.
    pub texcoords: Vec<[f32; 2]>,
    /// The diffuse texture file (resolved against the mesh file's folder), if the material names one.
    pub texture: Option<PathBuf>,
}

/// The mesh file formats read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// Wavefront OBJ (`.obj`), with `mtllib` materials and a `map_Kd` texture.
    Obj,
    /// STL (`.stl`), binary or ASCII.
    Stl,
    /// PLY (`.ply`), ASCII or binary, with a `face` element.
    Ply,
}

impl MeshFormat {
    /// The format of `path` by its extension (case-insensitive).
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `path` for any other extension.
    pub fn of(path: &Path) -> Result<MeshFormat> {
        let ext = path
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        match ext.as_str() {
            "obj" => Ok(MeshFormat::Obj),
            "stl" => Ok(MeshFormat::Stl),
            "ply" => Ok(MeshFormat::Ply),
            _ => Err(Error::invalid(
                path,
                "shape.file",
                format!("a mesh file ending in .obj, .stl or .ply, found `.{ext}`"),
            )),
        }
    }
}

/// An image texture of a mesh: its file, its bytes (PNG, as MuJoCo loads it) and its mean colour.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshTexture {
    /// The texture file.
    pub file: PathBuf,
    /// The file's bytes (a PNG).
    pub png: Vec<u8>,
    /// Mean colour of all pixels, RGB 0..1 (the stored, gamma-encoded values).
    pub mean_rgb: [f64; 3],
}

/// A checked mesh placed in the object frame: what a `kind = "mesh"` shape simulates, renders and
/// is judged by. Metres, object frame (bottom at z = 0, footprint box centred on the origin).
pub struct MeshGeometry {
    /// The mesh file.
    pub source: PathBuf,
    /// Vertices (with texture coordinates: one per coordinate pair; positions may repeat at seams).
    pub vertices: Vec<Point3>,
    /// Outward (counter-clockwise) triangles into `vertices`.
    pub faces: Vec<[u32; 3]>,
    /// Texture coordinates per vertex (u, v with v up, as in OBJ), or empty.
    pub texcoords: Vec<[f32; 2]>,
    /// The texture, when the material names one.
    pub texture: Option<MeshTexture>,
    /// The closed solid: vertices welded by position, triangles into them (degenerate ones dropped).
    pub solid: (Vec<Point3>, Vec<[u32; 3]>),
    /// Enclosed volume, m³.
    pub volume_m3: f64,
    /// What the checks repaired (stated, never silent: see [`check::Repairs`]).
    pub repairs: check::Repairs,
    /// SHA-256 of the placed solid (vertex bits and triangles): the decomposition cache's key.
    pub hash: [u8; 32],
    /// The convex parts, once computed ([`crate::world::decompose`]).
    pub(crate) parts: OnceLock<Arc<Vec<Vec<Point3>>>>,
    /// The MJCF text of the mesh and its parts, once written ([`crate::world::mjcf`]).
    pub(crate) mjcf: OnceLock<Arc<crate::world::mjcf::MeshMjcf>>,
}

impl std::fmt::Debug for MeshGeometry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MeshGeometry")
            .field("source", &self.source)
            .field("vertices", &self.vertices.len())
            .field("faces", &self.faces.len())
            .field("texture", &self.texture.as_ref().map(|t| &t.file))
            .field("volume_m3", &self.volume_m3)
            .finish()
    }
}

impl PartialEq for MeshGeometry {
    fn eq(&self, other: &Self) -> bool {
        self.hash == other.hash && self.texture == other.texture && self.texcoords == other.texcoords
    }
}

impl MeshGeometry {
    /// Lower and upper corners of the axis-aligned bounding box, object frame, metres.
    pub fn bounds(&self) -> (Point3, Point3) {
        bounds(&self.solid.0)
    }
}

fn bounds(points: &[Point3]) -> (Point3, Point3) {
    let mut lo = Point3::new(f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for p in points {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// The largest mesh, MTL or texture file read when `$GRASPSIM_MAX_INPUT_BYTES` is not set, bytes:
/// 256 MiB. Every vertex and face of a mesh is written into each scene's MJCF as text and MuJoCo
/// builds the mesh's hull and ray-cast hierarchy at every compile, so a mesh is meant to be a
/// simulation mesh, not a scan at full resolution: 256 MiB holds 5.6 million binary-STL triangles,
/// about 340 times the shipped YCB meshes (16 384 triangles in about 0.95 MB of OBJ text each). A
/// larger file is refused by its size before it is read; `$GRASPSIM_MAX_INPUT_BYTES`, when set,
/// replaces this limit as it does for every input.
pub const MAX_MESH_FILE_BYTES: u64 = 256 << 20;

/// Reads one mesh, MTL or texture file under [`MAX_MESH_FILE_BYTES`] (or `$GRASPSIM_MAX_INPUT_BYTES`).
fn read_mesh_file(path: &Path) -> Result<Vec<u8>> {
    let env = crate::error::MAX_INPUT_BYTES_ENV;
    let limit = if std::env::var_os(env).is_some() {
        crate::error::max_input_bytes()?
    } else {
        MAX_MESH_FILE_BYTES
    };
    crate::error::read_bytes_at_most(path, limit, env)
}

/// Reads, checks and places the mesh `path` (`scale`: file units → metres; `up`: the file's up axis).
///
/// # Errors
/// [`Error::Io`] or [`Error::Invalid`] naming the mesh, MTL or texture file and what was expected
/// (see [`check::check_mesh`]).
pub fn load_mesh(path: &Path, scale: f64, up: MeshUp) -> Result<MeshGeometry> {
    let bytes = read_mesh_file(path)?;
    let raw = parse_mesh(&bytes, path, &read_mesh_file)?;
    let texture = match &raw.texture {
        Some(file) => Some(read_texture(file, &read_mesh_file(file)?)?),
        None => None,
    };
    place(path, raw, texture, scale, up)
}

/// Parses mesh bytes of the format `path`'s extension names; `read` reads the files the mesh
/// refers to (an OBJ's MTL) by path. The fuzz entry.
///
/// # Errors
/// [`Error::Invalid`] naming `path` (or the MTL file) when the bytes are not such a mesh.
pub fn parse_mesh(bytes: &[u8], path: &Path, read: &dyn Fn(&Path) -> Result<Vec<u8>>) -> Result<RawMesh> {
    match MeshFormat::of(path)? {
        MeshFormat::Obj => obj::parse_obj(bytes, path, read),
        MeshFormat::Stl => stl::parse_stl(bytes, path),
        MeshFormat::Ply => ply::parse_ply(bytes, path),
    }
}

/// Decodes a texture image (`file` names it in errors): a PNG, as MuJoCo reads textures.
///
/// # Errors
/// [`Error::Invalid`] naming `file` when the bytes are not a PNG image.
pub(crate) fn read_texture(file: &Path, bytes: &[u8]) -> Result<MeshTexture> {
    let img = image::load_from_memory_with_format(bytes, image::ImageFormat::Png).map_err(|e| {
        Error::invalid(
            file,
            "texture",
            format!("a PNG image (the material's map_Kd), found bytes that do not decode: {e}"),
        )
    })?;
    let rgb = img.to_rgb8();
    let n = (rgb.width() as f64 * rgb.height() as f64).max(1.0);
    let mut sum = [0.0f64; 3];
    for p in rgb.pixels() {
        for (s, &c) in sum.iter_mut().zip(p.0.iter()) {
            *s += c as f64;
        }
    }
    Ok(MeshTexture {
        file: file.to_path_buf(),
        png: bytes.to_vec(),
        mean_rgb: sum.map(|s| s / n / 255.0),
    })
}

/// Checks `raw` and places it in the object frame.
fn place(
    path: &Path,
    raw: RawMesh,
    texture: Option<MeshTexture>,
    scale: f64,
    up: MeshUp,
) -> Result<MeshGeometry> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(Error::invalid(
            path,
            "shape.scale",
            format!("a positive factor, found {scale}"),
        ));
    }
    let checked = check::check_mesh(path, &raw)?;
    let turned: Vec<[f64; 3]> = raw
        .positions
        .iter()
        .map(|p| up.turn(p.map(|c| c * scale)))
        .collect();
    let welded_turned: Vec<Point3> = checked
        .weld_positions
        .iter()
        .map(|&i| Point3::from(turned[i as usize]))
        .collect();
    let (lo, hi) = bounds(&welded_turned);
    let shift = nalgebra::Vector3::new(-(lo.x + hi.x) / 2.0, -(lo.y + hi.y) / 2.0, -lo.z);
    let vertices: Vec<Point3> = turned.iter().map(|p| Point3::from(*p) + shift).collect();
    let solid_vertices: Vec<Point3> = welded_turned.iter().map(|p| p + shift).collect();
    let volume_m3 = check::signed_volume(&solid_vertices, &checked.solid_faces);
    let (faces, solid_faces) = (checked.faces, checked.solid_faces);
    let mut h = Sha256::new();
    for p in &solid_vertices {
        for c in p.coords.iter() {
            h.update(c.to_bits().to_le_bytes());
        }
    }
    for f in &solid_faces {
        for i in f {
            h.update(i.to_le_bytes());
        }
    }
    Ok(MeshGeometry {
        source: path.to_path_buf(),
        vertices,
        faces,
        texcoords: raw.texcoords,
        texture,
        solid: (solid_vertices, solid_faces),
        volume_m3,
        repairs: checked.repairs,
        hash: h.finalize().into(),
        parts: OnceLock::new(),
        mjcf: OnceLock::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_up_axis_is_a_proper_rotation_taking_it_to_z() {
        let cases = [
            (MeshUp::Z, [0.0, 0.0, 1.0]),
            (MeshUp::Y, [0.0, 1.0, 0.0]),
            (MeshUp::X, [1.0, 0.0, 0.0]),
            (MeshUp::NegZ, [0.0, 0.0, -1.0]),
            (MeshUp::NegY, [0.0, -1.0, 0.0]),
            (MeshUp::NegX, [-1.0, 0.0, 0.0]),
        ];
        for (up, axis) in cases {
            assert_eq!(up.turn(axis), [0.0, 0.0, 1.0], "{up:?}");
            let (a, b) = (up.turn([1.0, 0.0, 0.0]), up.turn([0.0, 1.0, 0.0]));
            let c = up.turn([0.0, 0.0, 1.0]);
            let cross = [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ];
            assert_eq!(cross, c, "{up:?} keeps handedness");
        }
    }
}

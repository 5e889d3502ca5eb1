//! The pictures of one trial for people: what [`TrialRunner::draw_trial_figures`] drew
//! ([`TrialFigures`]), and a camera view of the scene with the planned grasps drawn on it.
//!
//! [`TrialRunner::draw_trial_figures`]: crate::campaign::trial_runner::TrialRunner::draw_trial_figures

use crate::campaign::CampaignError;
use crate::grasp::plan::ObjectPlan;
use crate::math::Point3;

/// What [`TrialRunner::draw_trial_figures`] drew.
///
/// [`TrialRunner::draw_trial_figures`]: crate::campaign::trial_runner::TrialRunner::draw_trial_figures
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrialFigures {
    /// The PNG files written.
    pub written: Vec<std::path::PathBuf>,
    /// Why a picture of the trial was not drawn (the trial's own reason, not an error).
    pub skipped: Option<String>,
}

/// Renders `camera` of the model in `data`'s current state and draws each object's planned grasp
/// on it (points and axis, green when feasible, red when not; the centre in yellow), as a PNG.
pub(super) fn render_with_grasps(
    data: &mut crate::exec::ik::SimData<'_>,
    camera: &str,
    w: usize,
    h: usize,
    objects: &[&ObjectPlan],
    path: &std::path::Path,
) -> Result<(), CampaignError> {
    let figure = |e: crate::Error| CampaignError::Figure {
        path: path.to_path_buf(),
        source: std::sync::Arc::new(e),
    };
    let views = crate::sensor::stereo::render_views(data, &[camera], w, h).map_err(|e| figure(e.into()))?;
    let view = &views[0];
    let cv = crate::sensor::stereo::mujoco_camera_frame(&view.camera_pose);
    let intrinsics = crate::sensor::stereo::PinholeIntrinsics::from_fovy(w, h, view.fovy_rad.to_degrees())
        .map_err(|e| figure(crate::Error::simulator(e)))?;
    let mut rgb = view.rgb.clone();
    let project = |p: &Point3| intrinsics.project(&(cv.inverse() * p));
    for o in objects {
        let colour = if o.grasp.feasible {
            [40, 230, 40]
        } else {
            [230, 40, 40]
        };
        if let (Some(a), Some(b)) = (project(&o.grasp.p1), project(&o.grasp.p2)) {
            for i in 0..=100 {
                let t = i as f64 / 100.0;
                paint(
                    &mut rgb,
                    w,
                    h,
                    a.x + t * (b.x - a.x),
                    a.y + t * (b.y - a.y),
                    1,
                    colour,
                );
            }
            paint(&mut rgb, w, h, a.x, a.y, 4, colour);
            paint(&mut rgb, w, h, b.x, b.y, 4, colour);
        }
        if let Some(c) = project(&o.centre) {
            paint(&mut rgb, w, h, c.x, c.y, 3, [250, 230, 20]);
        }
    }
    image::save_buffer(path, &rgb, w as u32, h as u32, image::ExtendedColorType::Rgb8)
        .map_err(|e| figure(crate::Error::invalid(path, "PNG", e.to_string())))
}

/// Paints a filled square of half-size `r` pixels at (x, y) into an RGB image.
fn paint(rgb: &mut [u8], w: usize, h: usize, x: f64, y: f64, r: i64, colour: [u8; 3]) {
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    for yy in cy - r..=cy + r {
        for xx in cx - r..=cx + r {
            if xx >= 0 && yy >= 0 && (xx as usize) < w && (yy as usize) < h {
                let i = 3 * (yy as usize * w + xx as usize);
                rgb[i..i + 3].copy_from_slice(&colour);
            }
        }
    }
}

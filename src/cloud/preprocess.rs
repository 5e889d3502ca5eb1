//! Stage 1 of the planner in one call: geometric filter ([`crate::cloud::filter`]) then smoothing
//! ([`crate::cloud::smooth`]), with the time of each (the "filter" and "smooth" rows of the
//! paper's Table 1).

use crate::cloud::PointCloud;
use crate::cloud::filter::{FilterSettings, filter};
use crate::cloud::smooth::{SmoothSettings, mls_smooth_with_normals};
use std::time::Instant;

/// The pre-processed cloud and what it took.
#[derive(Debug, Clone, PartialEq)]
pub struct Preprocessed {
    /// The surviving points, smoothed; unorganised; the input's viewpoint, colours and sources
    /// follow the points. Normals: the MLS surface normals when smoothing ran (oriented toward the
    /// viewpoint when known, else to agree with the input's normals when it had them, else with an
    /// arbitrary sign); the input's normals when smoothing is off.
    pub cloud: PointCloud,
    /// Indices into the input cloud of the surviving points, ascending (one per output point).
    pub kept: Vec<usize>,
    /// Time of the geometric filter, milliseconds.
    pub filter_ms: f64,
    /// Time of the smoothing, milliseconds.
    pub smooth_ms: f64,
}

/// Filters and smooths `cloud`; see [`Preprocessed`].
pub fn preprocess_full(
    cloud: &PointCloud,
    filter_settings: &FilterSettings,
    smooth: &SmoothSettings,
) -> Preprocessed {
    let t0 = Instant::now();
    let kept = filter(cloud, filter_settings);
    let mut out = cloud.select(&kept);
    let filter_ms = t0.elapsed().as_secs_f64() * 1e3;
    let t1 = Instant::now();
    smooth_cloud(&mut out, smooth, cloud.viewpoint);
    let smooth_ms = t1.elapsed().as_secs_f64() * 1e3;
    Preprocessed {
        cloud: out,
        kept,
        filter_ms,
        smooth_ms,
    }
}

/// The smoothing step of [`preprocess_full`] on a filtered cloud, in place: positions smoothed and
/// normals set as [`Preprocessed::cloud`] says (`viewpoint`: the input cloud's). Does nothing when
/// `smooth` is off.
pub(crate) fn smooth_cloud(
    out: &mut PointCloud,
    smooth: &SmoothSettings,
    viewpoint: Option<crate::math::Point3>,
) {
    if smooth.enabled() {
        let (points, mut normals) = mls_smooth_with_normals(&out.points, smooth, viewpoint);
        if viewpoint.is_none()
            && let Some(old) = &out.normals
        {
            for (n, o) in normals.iter_mut().zip(old) {
                if n.dot(o) < 0.0 {
                    *n = -*n;
                }
            }
        }
        out.points = points;
        out.normals = Some(normals);
    }
}

/// [`preprocess_full`] as `(cloud, filter_ms, smooth_ms)`.
pub fn preprocess(
    cloud: &PointCloud,
    filter_settings: &FilterSettings,
    smooth: &SmoothSettings,
) -> (PointCloud, f64, f64) {
    let p = preprocess_full(cloud, filter_settings, smooth);
    (p.cloud, p.filter_ms, p.smooth_ms)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::synthetic::synthetic_table_scene;

    #[test]
    fn preprocess_keeps_attributes_aligned() {
        let (mut cloud, _) = synthetic_table_scene(30_000, 1);
        cloud.colors = Some((0..cloud.len()).map(|i| [(i % 256) as u8, 0, 0]).collect());
        let p = preprocess_full(&cloud, &FilterSettings::default(), &SmoothSettings::default());
        assert_eq!(p.cloud.len(), p.kept.len());
        assert!(p.kept.len() < cloud.len() && p.kept.len() > cloud.len() / 10);
        let colors = p.cloud.colors.as_ref().unwrap();
        for (k, &i) in p.kept.iter().enumerate() {
            assert_eq!(colors[k], [(i % 256) as u8, 0, 0]);
            assert!(
                (p.cloud.points[k] - cloud.points[i]).norm() < 0.01,
                "smoothing moves points by mm only"
            );
        }
        let normals = p.cloud.normals.as_ref().unwrap();
        let vp = cloud.viewpoint.unwrap();
        assert!(
            normals
                .iter()
                .zip(&p.cloud.points)
                .all(|(n, q)| n.dot(&(vp - q)) >= 0.0)
        );
        assert_eq!(p.cloud.viewpoint, cloud.viewpoint);
        let (c2, f_ms, s_ms) = preprocess(&cloud, &FilterSettings::default(), &SmoothSettings::default());
        assert_eq!(c2, p.cloud);
        assert!(f_ms >= 0.0 && s_ms >= 0.0);
    }

    #[test]
    fn empty_cloud_is_fine() {
        let p = preprocess_full(
            &PointCloud::default(),
            &FilterSettings::default(),
            &SmoothSettings::default(),
        );
        assert!(p.cloud.is_empty() && p.kept.is_empty());
    }
}

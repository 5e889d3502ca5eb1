//! The point cloud passed between stages: plain data, no behaviour beyond bookkeeping.

use crate::math::{Point3, Vector3};
use rayon::prelude::*;

/// Which sensor produced a point (for fused clouds).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointSource {
    /// The simulated pan/tilt laser range scanner.
    Laser,
    /// The simulated stereo camera.
    Stereo,
    /// Unknown (for example a cloud read from a file).
    Unknown,
}

/// A 2.5D point cloud in some frame (the world frame for simulated clouds; any frame for files).
///
/// `points` are metres. `colors`, `normals` and `sources`, when present, have one entry per point.
/// `width`/`height` describe an organised cloud (row-major, `width * height == points.len()`);
/// an unorganised cloud has `height == 1` and `width == points.len()`.
/// `viewpoint` is the sensor origin in the cloud's frame when known (used for the view plane
/// of the 2.5D triangulation and to orient normals).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PointCloud {
    /// Point positions, metres.
    pub points: Vec<Point3>,
    /// Optional RGB colour per point.
    pub colors: Option<Vec<[u8; 3]>>,
    /// Optional unit normal per point.
    pub normals: Option<Vec<Vector3>>,
    /// Optional sensor of origin per point.
    pub sources: Option<Vec<PointSource>>,
    /// Columns of an organised cloud (or `points.len()` when unorganised).
    pub width: usize,
    /// Rows of an organised cloud (1 when unorganised).
    pub height: usize,
    /// Sensor origin in the cloud's frame, metres, when known.
    pub viewpoint: Option<Point3>,
}

/// `values[i]` for every `i` of `indices`, in that order (parallel over chunks of indices on
/// rayon's current pool for long selections).
///
/// # Panics
/// When an index is out of range.
pub(crate) fn gather<T: Copy + Send + Sync>(values: &[T], indices: &[usize]) -> Vec<T> {
    indices
        .par_iter()
        .with_min_len(8192)
        .map(|&i| values[i])
        .collect()
}

impl PointCloud {
    /// An unorganised cloud of bare points.
    pub fn from_points(points: Vec<Point3>) -> Self {
        let n = points.len();
        PointCloud {
            points,
            width: n,
            height: 1,
            ..Default::default()
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// True when the cloud is organised (height > 1 and width*height == len).
    pub fn is_organised(&self) -> bool {
        self.height > 1 && self.width * self.height == self.points.len()
    }

    /// Where the cloud's sensor was (cloud frame, metres): [`PointCloud::viewpoint`] when set;
    /// else, for an organised cloud of at least 2 x 2 pixels, the origin of its frame — an
    /// organised cloud is its sensor's range image in the sensor's frame, and PCL's
    /// `sensor_origin_` is the origin unless set (a Kinect cloud saved by PCL carries the default
    /// `VIEWPOINT 0 0 0 1 0 0 0`); else `None` (an unorganised cloud in a robot or world frame says
    /// nothing about where its sensor was).
    pub fn sensor_origin(&self) -> Option<Point3> {
        self.viewpoint
            .or_else(|| (self.width > 1 && self.is_organised()).then(Point3::origin))
    }

    /// The sub-cloud of the given indices (attributes follow; the result is unorganised).
    /// Indices out of range are a programming error and panic.
    pub fn select(&self, indices: &[usize]) -> PointCloud {
        let points: Vec<Point3> = gather(&self.points, indices);
        let n = points.len();
        PointCloud {
            points,
            colors: self.colors.as_ref().map(|c| gather(c, indices)),
            normals: self.normals.as_ref().map(|c| gather(c, indices)),
            sources: self.sources.as_ref().map(|c| gather(c, indices)),
            width: n,
            height: 1,
            viewpoint: self.viewpoint,
        }
    }

    /// Appends another cloud (attributes kept only where both clouds have them; the result is
    /// unorganised; the viewpoint of `self` is kept).
    pub fn append(&mut self, other: &PointCloud) {
        fn merge<T: Clone>(a: &mut Option<Vec<T>>, b: &Option<Vec<T>>) {
            match (a.as_mut(), b) {
                (Some(va), Some(vb)) => va.extend_from_slice(vb),
                _ => *a = None,
            }
        }
        let (empty_self, empty_other) = (self.points.is_empty(), other.points.is_empty());
        if empty_self {
            let viewpoint = self.viewpoint.or(other.viewpoint);
            *self = other.clone();
            self.viewpoint = viewpoint;
        } else if !empty_other {
            merge(&mut self.colors, &other.colors);
            merge(&mut self.normals, &other.normals);
            merge(&mut self.sources, &other.sources);
            self.points.extend_from_slice(&other.points);
        }
        self.width = self.points.len();
        self.height = 1;
    }

    /// Removes points with a non-finite coordinate (returns how many were dropped).
    pub fn drop_non_finite(&mut self) -> usize {
        let keep: Vec<usize> = (0..self.points.len())
            .filter(|&i| self.points[i].coords.iter().all(|v| v.is_finite()))
            .collect();
        let dropped = self.points.len() - keep.len();
        if dropped > 0 {
            let viewpoint = self.viewpoint;
            *self = self.select(&keep);
            self.viewpoint = viewpoint;
        }
        dropped
    }

    /// Applies a rigid transform to points, normals and viewpoint.
    pub fn transform(&mut self, pose: &crate::math::Iso3) {
        for p in &mut self.points {
            *p = pose * *p;
        }
        if let Some(ns) = &mut self.normals {
            for n in ns {
                *n = pose.rotation * *n;
            }
        }
        self.viewpoint = self.viewpoint.map(|v| pose * v);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn select_and_append_keep_attributes_consistent() {
        let mut a = PointCloud::from_points(vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0)]);
        a.colors = Some(vec![[1, 2, 3], [4, 5, 6]]);
        let b = a.select(&[1]);
        assert_eq!(b.points, vec![Point3::new(1.0, 0.0, 0.0)]);
        assert_eq!(b.colors, Some(vec![[4, 5, 6]]));
        let mut c = a.clone();
        c.append(&PointCloud::from_points(vec![Point3::new(0.0, 1.0, 0.0)]));
        assert_eq!(c.len(), 3);
        assert_eq!(c.colors, None, "colour is dropped when one side lacks it");
        assert_eq!(c.width, 3);
    }

    #[test]
    fn non_finite_points_are_dropped() {
        let mut a = PointCloud::from_points(vec![Point3::origin(), Point3::new(f64::NAN, 0.0, 0.0)]);
        assert_eq!(a.drop_non_finite(), 1);
        assert_eq!(a.len(), 1);
    }
}

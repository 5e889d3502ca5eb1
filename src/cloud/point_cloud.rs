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
///
/// # Examples
///
/// A cloud from your own points (here a 20 cm square patch of table at z = 0 and a 5 cm cube
/// on it, world frame, metres), with the sensor's position, ready for a planner:
///
/// ```
/// use graspsim::cloud::{PointCloud, PointSource};
/// use graspsim::math::{Iso3, Point3, Vector3};
///
/// let mut points = Vec::new();
/// for i in 0..=40 {
///     for j in 0..=40 {
///         let (x, y) = (-0.1 + 0.005 * i as f64, -0.1 + 0.005 * j as f64);
///         points.push(Point3::new(x, y, 0.0)); // table
///         if x.abs() <= 0.025 && y.abs() <= 0.025 {
///             points.push(Point3::new(x, y, 0.05)); // the cube's top
///         }
///     }
/// }
/// let mut cloud = PointCloud::from_points(points);
/// cloud.viewpoint = Some(Point3::new(0.0, -0.6, 0.7));
/// cloud.sources = Some(vec![PointSource::Laser; cloud.len()]);
/// assert_eq!((cloud.width, cloud.height), (cloud.len(), 1)); // unorganised
///
/// // Moving the cloud moves its viewpoint with it (poses map child to parent frame).
/// cloud.transform(&Iso3::translation(0.0, 0.0, 0.75)); // the table top 75 cm up
/// assert_eq!(cloud.viewpoint, Some(Point3::new(0.0, -0.6, 1.45)));
/// assert!(cloud.points.iter().all(|p| p.z >= 0.75 - 1e-12));
///
/// // Points without depth (NaN) can be dropped; the attributes follow.
/// cloud.points[0] = Point3::from(Vector3::repeat(f64::NAN));
/// assert_eq!(cloud.drop_non_finite(), 1);
/// assert_eq!(cloud.sources.as_ref().map(Vec::len), Some(cloud.len()));
/// ```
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
    pub(crate) fn is_organised(&self) -> bool {
        self.height > 1 && self.width * self.height == self.points.len()
    }

    /// Where the cloud's sensor was (cloud frame, metres): [`PointCloud::viewpoint`] when set;
    /// else, for an organised cloud of at least 2 x 2 pixels whose pixel order is a projection
    /// from the frame's origin ([`PointCloud::is_projection_from`]), the origin — a range image
    /// saved in its sensor's frame, as PCL leaves `sensor_origin_` at the origin unless set (a
    /// Kinect cloud saved by PCL carries the default `VIEWPOINT 0 0 0 1 0 0 0`); else `None` (an
    /// unorganised cloud, or an organised one moved into a robot or world frame, says nothing
    /// about where its sensor was).
    pub(crate) fn sensor_origin(&self) -> Option<Point3> {
        self.viewpoint.or_else(|| {
            (self.width > 1 && self.is_organised() && self.is_projection_from(&Point3::origin()))
                .then(Point3::origin)
        })
    }

    /// True when the organised cloud's pixel order is what a projective sensor at `o` gives: along
    /// each row, the direction from `o` to each finite point turns the same way from one point to
    /// the next (a sensor's ray directions turn steadily across its image and its range noise lies
    /// along the ray, so no pair turns back). Seen from any other point, the pixels on two sides
    /// of a depth edge turn back. Every fourth row is tested; the cloud passes when fewer than
    /// 0.5 % of the tested pairs of neighbouring finite points turn against the rows' common turn,
    /// and at least 100 pairs were tested. False for an unorganised cloud.
    pub(crate) fn is_projection_from(&self, o: &Point3) -> bool {
        if !(self.width > 1 && self.is_organised()) {
            return false;
        }
        let dir = |p: &Point3| {
            let d = p - o;
            (p.coords.iter().all(|v| v.is_finite()) && d.norm() > 1e-9).then(|| d.normalize())
        };
        let mut turns: Vec<Vector3> = Vec::new();
        for row in self.points.chunks(self.width).step_by(4) {
            let mut last: Option<Vector3> = None;
            for p in row {
                if let Some(d) = dir(p) {
                    if let Some(l) = last {
                        turns.push(l.cross(&d));
                    }
                    last = Some(d);
                }
            }
        }
        if turns.len() < 100 {
            return false;
        }
        let common = turns.iter().fold(Vector3::zeros(), |a, t| a + t);
        let against = turns.iter().filter(|t| t.dot(&common) < 0.0).count();
        (against as f64) < 0.005 * turns.len() as f64
    }

    /// The sub-cloud of the given indices (attributes follow; the result is unorganised).
    /// Indices out of range are a programming error and panic.
    pub(crate) fn select(&self, indices: &[usize]) -> PointCloud {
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
    /// A pinhole image (40 x 30 pixels) of a box 0.5 m in front of a wall 1 m away, taken at the
    /// origin of its frame.
    fn pinhole_image() -> PointCloud {
        let (w, h) = (40usize, 30usize);
        let mut points = Vec::new();
        for v in 0..h {
            for u in 0..w {
                let d = Vector3::new((u as f64 - 20.0) / 40.0, (v as f64 - 15.0) / 40.0, 1.0);
                let z = if (15..25).contains(&u) && (10..20).contains(&v) {
                    0.5
                } else {
                    1.0
                };
                points.push(Point3::from(d * z));
            }
        }
        let mut c = PointCloud::from_points(points);
        (c.width, c.height) = (w, h);
        c
    }

    #[test]
    fn an_organised_image_has_its_sensor_at_the_origin_only_when_seen_from_there() {
        let image = pinhole_image();
        assert!(image.is_projection_from(&Point3::origin()));
        assert_eq!(image.sensor_origin(), Some(Point3::origin()));
        // A set viewpoint wins.
        let mut set = image.clone();
        set.viewpoint = Some(Point3::new(0.0, 0.0, -1.0));
        assert_eq!(set.sensor_origin(), set.viewpoint);
        // The same image moved into another frame (sensor 0.3 m to the side and 0.4 m back of
        // that frame's origin): the box's edges turn back seen from the origin.
        let mut moved = image.clone();
        for p in &mut moved.points {
            *p += Vector3::new(0.3, -0.2, 0.4);
        }
        assert!(!moved.is_projection_from(&Point3::origin()));
        assert_eq!(moved.sensor_origin(), None);
        // Unorganised, or one row: no sensor assumed.
        let mut flat = image.clone();
        (flat.width, flat.height) = (flat.points.len(), 1);
        assert_eq!(flat.sensor_origin(), None);
    }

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

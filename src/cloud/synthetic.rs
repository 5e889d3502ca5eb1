//! Deterministic synthetic table scenes for tests and benchmarks: boxes and cylinders standing on a
//! table, scanned by a pan/tilt range sensor from one viewpoint (ray casting), with range noise and
//! outliers, and the objects' shapes and poses as ground truth.
//!
//! World frame as in [`crate::math`]: z up, metres, the table top is the plane z = 0 centred on
//! the origin. The scan is a regular grid of rays in (pan, tilt) around the direction from the
//! viewpoint to the table centre, sized so the cloud has the requested number of points; only the
//! nearest surface along each ray returns a point (occlusion as a real sensor sees it).

use crate::cloud::PointCloud;
use crate::math::{Iso3, Point3, Vector3, any_orthogonal};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// The shape of a synthetic object, in its own frame (centred on the origin, axis along z).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SyntheticShape {
    /// A box with the given half extents along its x, y, z axes, metres.
    Box {
        /// Half extents, metres.
        half_extents: Vector3,
    },
    /// A cylinder around the z axis.
    Cylinder {
        /// Radius, metres.
        radius: f64,
        /// Half of the height, metres.
        half_height: f64,
    },
}

/// One object of a synthetic scene (ground truth).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SyntheticObject {
    /// A name for messages.
    pub name: String,
    /// Shape in the object frame.
    pub shape: SyntheticShape,
    /// Object frame (shape centre, shape axes) in the world frame.
    pub pose: Iso3,
}

impl SyntheticObject {
    /// An object standing upright on the table (z = 0) at (x, y), rotated by `yaw_rad` about z.
    pub fn standing(name: &str, shape: SyntheticShape, x: f64, y: f64, yaw_rad: f64) -> Self {
        let half_height = match shape {
            SyntheticShape::Box { half_extents } => half_extents.z,
            SyntheticShape::Cylinder { half_height, .. } => half_height,
        };
        let pose = Iso3::new(Vector3::new(x, y, half_height), Vector3::z() * yaw_rad);
        SyntheticObject {
            name: name.to_string(),
            shape,
            pose,
        }
    }

    /// Distance along the ray `origin + t * dir` (`dir` unit, world frame) to the first hit with
    /// the object's surface, for t > 0.
    pub fn ray_hit(&self, origin: &Point3, dir: &Vector3) -> Option<f64> {
        let o = self.pose.inverse_transform_point(origin);
        let d = self.pose.inverse_transform_vector(dir);
        match self.shape {
            SyntheticShape::Box { half_extents } => ray_box(&o, &d, &half_extents),
            SyntheticShape::Cylinder { radius, half_height } => ray_cylinder(&o, &d, radius, half_height),
        }
    }

    /// Signed distance from a world point to the object's surface (negative inside), metres;
    /// exact for cylinders and boxes outside, a lower bound on the depth inside boxes.
    pub fn surface_distance(&self, p: &Point3) -> f64 {
        let q = self.pose.inverse_transform_point(p);
        match self.shape {
            SyntheticShape::Box { half_extents } => {
                let d = q.coords.abs() - half_extents;
                d.sup(&Vector3::zeros()).norm() + d.max().min(0.0)
            }
            SyntheticShape::Cylinder { radius, half_height } => {
                let dr = q.xy().coords.norm() - radius;
                let dz = q.z.abs() - half_height;
                nalgebra::Vector2::new(dr.max(0.0), dz.max(0.0)).norm() + dr.max(dz).min(0.0)
            }
        }
    }

    /// Height of the object's top above the table (its frame's z axis assumed vertical), metres.
    pub fn top_z(&self) -> f64 {
        let h = match self.shape {
            SyntheticShape::Box { half_extents } => half_extents.z,
            SyntheticShape::Cylinder { half_height, .. } => half_height,
        };
        self.pose.translation.vector.z + h
    }
}

/// Slab test of a ray against the axis-aligned box `[-h, h]`.
fn ray_box(o: &Point3, d: &Vector3, h: &Vector3) -> Option<f64> {
    let (mut t0, mut t1) = (f64::NEG_INFINITY, f64::INFINITY);
    for a in 0..3 {
        if d[a].abs() < 1e-15 {
            if o[a].abs() > h[a] {
                return None;
            }
            continue;
        }
        let inv = 1.0 / d[a];
        let (mut ta, mut tb) = ((-h[a] - o[a]) * inv, (h[a] - o[a]) * inv);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        t0 = t0.max(ta);
        t1 = t1.min(tb);
    }
    if t0 > t1 || t1 <= 0.0 {
        return None;
    }
    Some(if t0 > 0.0 { t0 } else { t1 })
}

/// Ray against the closed cylinder of radius `r` around z, |z| ≤ `hh`.
fn ray_cylinder(o: &Point3, d: &Vector3, r: f64, hh: f64) -> Option<f64> {
    let mut best = f64::INFINITY;
    let a = d.x * d.x + d.y * d.y;
    if a > 1e-15 {
        let b = o.x * d.x + o.y * d.y;
        let c = o.x * o.x + o.y * o.y - r * r;
        let disc = b * b - a * c;
        if disc >= 0.0 {
            let s = disc.sqrt();
            for t in [(-b - s) / a, (-b + s) / a] {
                if t > 0.0 && (o.z + t * d.z).abs() <= hh {
                    best = best.min(t);
                }
            }
        }
    }
    if d.z.abs() > 1e-15 {
        for zc in [-hh, hh] {
            let t = (zc - o.z) / d.z;
            if t > 0.0 {
                let (x, y) = (o.x + t * d.x, o.y + t * d.y);
                if x * x + y * y <= r * r {
                    best = best.min(t);
                }
            }
        }
    }
    best.is_finite().then_some(best)
}

/// How a synthetic scene is scanned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SyntheticSettings {
    /// Sensor origin, world frame, metres. Default (0, -0.6, 0.7): in front of and above the table.
    pub viewpoint: Point3,
    /// Half size of the table top along x and y, metres. Default (0.4, 0.3).
    pub table_half_extents: [f64; 2],
    /// Whether the table returns points (false: like the paper's laser on the blue table).
    /// Default true.
    pub table_visible: bool,
    /// Standard deviation of the Gaussian range noise along each ray, metres. Default 0.001.
    pub range_noise_m: f64,
    /// Fraction of the points that are outliers, uniform in the box over the table up to
    /// 0.3 m. Default 0.003.
    pub outlier_fraction: f64,
}

impl Default for SyntheticSettings {
    fn default() -> Self {
        SyntheticSettings {
            viewpoint: Point3::new(0.0, -0.6, 0.7),
            table_half_extents: [0.4, 0.3],
            table_visible: true,
            range_noise_m: 0.001,
            outlier_fraction: 0.003,
        }
    }
}

/// The five objects of [`synthetic_table_scene`]: three boxes and two cylinders at fixed slots
/// (each at least 5 cm from its neighbours, none hiding another from the default viewpoint), each
/// moved by up to 1 cm and turned by up to ±0.3 rad by `seed`.
pub fn five_objects(seed: u64) -> Vec<SyntheticObject> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_0b1e);
    let b = |x: f64, y: f64, z: f64| SyntheticShape::Box {
        half_extents: Vector3::new(x, y, z),
    };
    let c = |r: f64, hh: f64| SyntheticShape::Cylinder {
        radius: r,
        half_height: hh,
    };
    let slots = [
        ("tall_box", b(0.03, 0.025, 0.07), -0.22, 0.06, 0.3),
        ("flat_box", b(0.06, 0.04, 0.025), -0.02, 0.13, -0.2),
        ("wide_cylinder", c(0.04, 0.06), 0.2, 0.08, 0.0),
        ("thin_cylinder", c(0.025, 0.08), -0.1, -0.1, 0.0),
        ("cube", b(0.035, 0.035, 0.035), 0.1, -0.1, 0.6),
    ];
    slots
        .iter()
        .map(|&(name, shape, x, y, yaw)| {
            let dx = rng.random_range(-0.01..=0.01);
            let dy = rng.random_range(-0.01..=0.01);
            let dyaw = rng.random_range(-0.3..=0.3);
            SyntheticObject::standing(name, shape, x + dx, y + dy, yaw + dyaw)
        })
        .collect()
}

/// The default benchmark scene: [`five_objects`] on a visible table, scanned with
/// [`SyntheticSettings::default`], exactly `n_points` points (world frame, viewpoint set).
///
/// # Examples
///
/// ```
/// use graspsim::cloud::synthetic::synthetic_table_scene;
///
/// let (cloud, objects) = synthetic_table_scene(10_000, 42);
/// assert_eq!(cloud.len(), 10_000);
/// assert_eq!(objects.len(), 5);
/// // World frame, metres, z up: the sensor in front of and above the table (z = 0), every
/// // object standing on it, and the same scene again for the same seed.
/// assert_eq!(cloud.viewpoint.map(|v| v.z), Some(0.7));
/// assert!(objects.iter().all(|o| (o.top_z() - 2.0 * o.pose.translation.z).abs() < 1e-9));
/// assert_eq!(synthetic_table_scene(10_000, 42).0, cloud);
/// ```
pub fn synthetic_table_scene(n_points: usize, seed: u64) -> (PointCloud, Vec<SyntheticObject>) {
    let objects = five_objects(seed);
    let cloud = synthetic_scene(n_points, &objects, &SyntheticSettings::default(), seed);
    (cloud, objects)
}

/// The scan frame: forward toward the table centre, right, up.
struct ScanFrame {
    origin: Point3,
    forward: Vector3,
    right: Vector3,
    up: Vector3,
}

impl ScanFrame {
    fn new(origin: Point3) -> Self {
        ScanFrame::toward(origin, Point3::origin())
    }

    fn toward(origin: Point3, target: Point3) -> Self {
        let forward = (target - origin).try_normalize(1e-12).unwrap_or(-Vector3::z());
        let right = forward
            .cross(&Vector3::z())
            .try_normalize(1e-9)
            .unwrap_or_else(|| any_orthogonal(&forward));
        let up = right.cross(&forward);
        ScanFrame {
            origin,
            forward,
            right,
            up,
        }
    }

    /// (pan, tilt) of a world point.
    fn angles(&self, p: &Point3) -> (f64, f64) {
        let d = p - self.origin;
        let (f, r, u) = (d.dot(&self.forward), d.dot(&self.right), d.dot(&self.up));
        (r.atan2(f), u.atan2(f.hypot(r)))
    }

    /// Unit ray direction of (pan, tilt).
    fn ray(&self, pan: f64, tilt: f64) -> Vector3 {
        (self.forward * (tilt.cos() * pan.cos())
            + self.right * (tilt.cos() * pan.sin())
            + self.up * tilt.sin())
        .normalize()
    }
}

/// Distance to the nearest surface along a ray, if any.
fn cast(
    origin: &Point3,
    dir: &Vector3,
    objects: &[SyntheticObject],
    settings: &SyntheticSettings,
) -> Option<f64> {
    let mut best = f64::INFINITY;
    for o in objects {
        if let Some(t) = o.ray_hit(origin, dir) {
            best = best.min(t);
        }
    }
    if settings.table_visible && dir.z < 0.0 {
        let t = -origin.z / dir.z;
        let p = origin + dir * t;
        let [hx, hy] = settings.table_half_extents;
        if t > 0.0 && p.x.abs() <= hx && p.y.abs() <= hy {
            best = best.min(t);
        }
    }
    best.is_finite().then_some(best)
}

/// Scans `objects` (and the table) with `settings`; returns exactly `n_points` points (fewer only
/// when nothing is in view), surface points in scan order followed by the outliers. Deterministic
/// for equal arguments.
///
/// # Examples
///
/// A cylinder of 3 cm radius and 12 cm height on a table the sensor cannot see (as the paper's
/// red laser could not see its blue table), without noise or outliers:
///
/// ```
/// use graspsim::cloud::synthetic::{SyntheticObject, SyntheticSettings, SyntheticShape, synthetic_scene};
///
/// let can = SyntheticShape::Cylinder { radius: 0.03, half_height: 0.06 };
/// let objects = [SyntheticObject::standing("can", can, 0.05, 0.0, 0.0)];
/// let settings = SyntheticSettings {
///     table_visible: false,
///     range_noise_m: 0.0,
///     outlier_fraction: 0.0,
///     ..SyntheticSettings::default()
/// };
/// let cloud = synthetic_scene(5_000, &objects, &settings, 1);
/// assert_eq!(cloud.len(), 5_000);
/// // Every point lies on the can's surface (metres), between the table and its top.
/// for p in &cloud.points {
///     assert!(objects[0].surface_distance(p).abs() < 1e-9);
///     assert!(p.z > -1e-9 && p.z < 0.12 + 1e-9);
/// }
/// ```
pub fn synthetic_scene(
    n_points: usize,
    objects: &[SyntheticObject],
    settings: &SyntheticSettings,
    seed: u64,
) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let frame = ScanFrame::new(settings.viewpoint);
    let [hx, hy] = settings.table_half_extents;
    // The angular window: the table corners and the objects' bounding corners.
    let mut corners: Vec<Point3> = Vec::new();
    if settings.table_visible {
        corners.extend([(-hx, -hy), (hx, -hy), (-hx, hy), (hx, hy)].map(|(x, y)| Point3::new(x, y, 0.0)));
    }
    for o in objects {
        let r = match o.shape {
            SyntheticShape::Box { half_extents } => half_extents.norm(),
            SyntheticShape::Cylinder { radius, half_height } => radius.hypot(half_height),
        };
        let c = Point3::from(o.pose.translation.vector);
        for dx in [-r, r] {
            for dy in [-r, r] {
                for dz in [-r, r] {
                    corners.push(c + Vector3::new(dx, dy, dz));
                }
            }
        }
    }
    let n_out = ((n_points as f64) * settings.outlier_fraction.clamp(0.0, 1.0)).round() as usize;
    let n_surf = n_points - n_out;
    let mut cloud = PointCloud::from_points(Vec::new());
    cloud.viewpoint = Some(settings.viewpoint);
    if corners.is_empty() || n_points == 0 {
        return cloud;
    }
    let (mut p0, mut p1, mut t0, mut t1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for c in &corners {
        let (p, t) = frame.angles(c);
        p0 = p0.min(p);
        p1 = p1.max(p);
        t0 = t0.min(t);
        t1 = t1.max(t);
    }
    let (span_p, span_t) = ((p1 - p0).max(1e-6), (t1 - t0).max(1e-6));
    let noise = Normal::new(0.0, settings.range_noise_m.max(0.0)).unwrap_or(Normal::new(0.0, 0.0).unwrap());

    // Grid columns x rows with cols/rows = span_p/span_t; grow until enough rays hit.
    let mut hit_fraction = {
        let (mut hits, n) = (0usize, 64usize);
        for i in 0..n {
            for j in 0..n {
                let d = frame.ray(
                    p0 + span_p * (i as f64 + 0.5) / n as f64,
                    t0 + span_t * (j as f64 + 0.5) / n as f64,
                );
                hits += cast(&frame.origin, &d, objects, settings).is_some() as usize;
            }
        }
        (hits as f64 / (n * n) as f64).max(1e-3)
    };
    let mut surface: Vec<Point3> = Vec::new();
    for _ in 0..8 {
        let rays = (n_surf as f64 / hit_fraction * 1.02).ceil().max(16.0);
        let rows = ((rays * span_t / span_p).sqrt().ceil() as usize).max(2);
        let cols = ((rays / rows as f64).ceil() as usize).max(2);
        surface.clear();
        surface.reserve(n_surf + n_surf / 20);
        for r in 0..rows {
            let tilt = t1 - span_t * (r as f64 + 0.5) / rows as f64;
            for c in 0..cols {
                let pan = p0 + span_p * (c as f64 + 0.5) / cols as f64;
                let d = frame.ray(pan, tilt);
                if let Some(t) = cast(&frame.origin, &d, objects, settings) {
                    surface.push(frame.origin + d * (t + noise.sample(&mut rng)));
                }
            }
        }
        if surface.len() >= n_surf {
            break;
        }
        hit_fraction = (surface.len() as f64 / (rows * cols) as f64).max(1e-3) * 0.98;
    }
    if surface.len() > n_surf {
        let surplus = surface.len() - n_surf;
        let mut drop = vec![false; surface.len()];
        for i in rand::seq::index::sample(&mut rng, surface.len(), surplus) {
            drop[i] = true;
        }
        let mut k = 0;
        surface.retain(|_| {
            k += 1;
            !drop[k - 1]
        });
    }
    let mut points = surface;
    for _ in 0..n_out {
        points.push(Point3::new(
            rng.random_range(-hx..=hx),
            rng.random_range(-hy..=hy),
            rng.random_range(0.0..=0.3),
        ));
    }
    let n = points.len();
    cloud.points = points;
    cloud.width = n;
    cloud.height = 1;
    cloud
}

/// A room around a synthetic table scene, for the planner's tests on clouds that see more than
/// the table: an organised scan (`width` x `height` rays, row-major, non-finite points where a ray
/// hits nothing) from `viewpoint` toward `target`, of the objects, the table top (a rectangle at
/// z = 0 centred on the origin), and optionally the floor, a wall and floating patches. World
/// frame, z up, metres.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RoomSettings {
    /// Sensor origin, metres. Default (0, -1.1, 0.75).
    pub viewpoint: Point3,
    /// Where the sensor looks, metres. Default (0, 0.1, 0).
    pub target: Point3,
    /// Horizontal and vertical field of view, radians. Default (1.0, 0.78) (a Kinect's 57° x 43°
    /// and a little more).
    pub fov_rad: [f64; 2],
    /// Rays across and down. Default 640 x 480.
    pub width: usize,
    /// Rows of rays. Default 480.
    pub height: usize,
    /// Half size of the table top along x and y, metres. Default (0.8, 0.5) (a 1.6 x 1.0 m table).
    pub table_half_extents: [f64; 2],
    /// Height of the floor (z), metres, or none. Default `Some(-0.75)`.
    pub floor_z: Option<f64>,
    /// A wall `y = wall_y` facing the sensor (from the floor, or 1 m below the table, to 1.5 m
    /// above the table), or none. Default `None`.
    pub wall_y: Option<f64>,
    /// Horizontal square patches `(centre, half side)`, metres: another surface far away, or
    /// clumps of far-range noise. Default none.
    pub patches: Vec<(Point3, f64)>,
    /// Standard deviation of the Gaussian range noise along each ray, metres. Default 0.001.
    pub range_noise_m: f64,
    /// Rays farther than this return nothing, metres. Default 4.
    pub max_range_m: f64,
}

impl Default for RoomSettings {
    fn default() -> Self {
        RoomSettings {
            viewpoint: Point3::new(0.0, -1.1, 0.75),
            target: Point3::new(0.0, 0.1, 0.0),
            fov_rad: [1.0, 0.78],
            width: 640,
            height: 480,
            table_half_extents: [0.8, 0.5],
            floor_z: Some(-0.75),
            wall_y: None,
            patches: Vec::new(),
            range_noise_m: 0.001,
            max_range_m: 4.0,
        }
    }
}

/// The rotation from the world frame to the sensor's optical frame of [`synthetic_room_scan`]
/// (x right, y down, z forward), as a map of world vectors to optical coordinates.
pub fn room_camera_rotation(settings: &RoomSettings) -> nalgebra::Rotation3<f64> {
    let frame = ScanFrame::toward(settings.viewpoint, settings.target);
    // Rows of the matrix: the optical axes in world coordinates.
    nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_rows(&[
        frame.right.transpose(),
        (-frame.up).transpose(),
        frame.forward.transpose(),
    ]))
}

/// `world` (a scan of [`synthetic_room_scan`]) in the sensor's optical frame (x right, y down,
/// z forward; see [`room_camera_rotation`]), organised as scanned; with the sensor at the origin
/// as its viewpoint, or without a viewpoint (as a camera-frame PCD file with PCL's default
/// VIEWPOINT reads).
pub fn room_camera_cloud(world: &PointCloud, settings: &RoomSettings, keep_viewpoint: bool) -> PointCloud {
    let r = room_camera_rotation(settings);
    PointCloud {
        points: world
            .points
            .iter()
            .map(|p| Point3::from(r * (p - settings.viewpoint)))
            .collect(),
        viewpoint: keep_viewpoint.then(Point3::origin),
        ..world.clone()
    }
}

/// Scans `objects` in the room of `settings` (see [`RoomSettings`]); the cloud is organised
/// (`width` x `height`), in the world frame, with its viewpoint set. Deterministic for equal
/// arguments.
pub fn synthetic_room_scan(objects: &[SyntheticObject], settings: &RoomSettings, seed: u64) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, settings.range_noise_m.max(0.0)).unwrap_or(Normal::new(0.0, 0.0).unwrap());
    let frame = ScanFrame::toward(settings.viewpoint, settings.target);
    let (w, h) = (settings.width.max(1), settings.height.max(1));
    let o = settings.viewpoint;
    let mut points = Vec::with_capacity(w * h);
    for r in 0..h {
        for c in 0..w {
            // A pinhole: pixel centres on the image plane at unit distance.
            let u = ((c as f64 + 0.5) / w as f64 - 0.5) * 2.0 * (settings.fov_rad[0] / 2.0).tan();
            let v = (0.5 - (r as f64 + 0.5) / h as f64) * 2.0 * (settings.fov_rad[1] / 2.0).tan();
            let dir = (frame.forward + frame.right * u + frame.up * v).normalize();
            let mut best = f64::INFINITY;
            for ob in objects {
                if let Some(t) = ob.ray_hit(&o, &dir) {
                    best = best.min(t);
                }
            }
            let mut plane_z = |z: f64, inside: &dyn Fn(&Point3) -> bool| {
                if dir.z.abs() > 1e-12 {
                    let t = (z - o.z) / dir.z;
                    if t > 0.0 && inside(&(o + dir * t)) {
                        best = best.min(t);
                    }
                }
            };
            let [hx, hy] = settings.table_half_extents;
            plane_z(0.0, &|p| p.x.abs() <= hx && p.y.abs() <= hy);
            if let Some(fz) = settings.floor_z {
                plane_z(fz, &|_| true);
            }
            for (centre, half) in &settings.patches {
                plane_z(centre.z, &|p| {
                    (p.x - centre.x).abs() <= *half && (p.y - centre.y).abs() <= *half
                });
            }
            if let Some(wy) = settings.wall_y
                && dir.y.abs() > 1e-12
            {
                let t = (wy - o.y) / dir.y;
                let low = settings.floor_z.unwrap_or(-1.0);
                let p = o + dir * t;
                if t > 0.0 && p.z >= low && p.z <= 1.5 {
                    best = best.min(t);
                }
            }
            let e = noise.sample(&mut rng);
            points.push(if best <= settings.max_range_m {
                o + dir * (best + e)
            } else {
                Point3::new(f64::NAN, f64::NAN, f64::NAN)
            });
        }
    }
    PointCloud {
        width: w,
        height: h,
        viewpoint: Some(o),
        ..PointCloud::from_points(points)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_count_deterministic_and_on_surfaces() {
        let (cloud, objects) = synthetic_table_scene(20_000, 3);
        assert_eq!(cloud.len(), 20_000);
        assert_eq!(synthetic_table_scene(20_000, 3).0, cloud);
        let n_out = 60;
        let surf = &cloud.points[..cloud.len() - n_out];
        let mut on_objects = vec![0usize; objects.len()];
        for p in surf {
            let d_obj = objects
                .iter()
                .map(|o| o.surface_distance(p).abs())
                .fold(f64::INFINITY, f64::min);
            assert!(d_obj < 0.006 || p.z.abs() < 0.006, "{p:?} on no surface");
            for (k, o) in objects.iter().enumerate() {
                if o.surface_distance(p).abs() < 0.006 && p.z > 0.01 {
                    on_objects[k] += 1;
                }
            }
        }
        assert!(
            on_objects.iter().all(|&c| c > 200),
            "every object is seen: {on_objects:?}"
        );
    }

    #[test]
    fn objects_are_separated() {
        for seed in 0..20 {
            let objs = five_objects(seed);
            for (i, a) in objs.iter().enumerate() {
                for b in &objs[i + 1..] {
                    let ca = a.pose.translation.vector.xy();
                    let cb = b.pose.translation.vector.xy();
                    let radius = |o: &SyntheticObject| match o.shape {
                        SyntheticShape::Box { half_extents } => half_extents.xy().norm(),
                        SyntheticShape::Cylinder { radius, .. } => radius,
                    };
                    assert!((ca - cb).norm() - radius(a) - radius(b) > 0.05);
                }
            }
        }
    }

    #[test]
    fn ray_hits_are_analytic() {
        let b = SyntheticObject::standing(
            "b",
            SyntheticShape::Box {
                half_extents: Vector3::new(0.1, 0.1, 0.1),
            },
            0.0,
            0.0,
            0.0,
        );
        let t = b.ray_hit(&Point3::new(0.0, 0.0, 1.0), &-Vector3::z()).unwrap();
        assert!((t - 0.8).abs() < 1e-12);
        let c = SyntheticObject::standing(
            "c",
            SyntheticShape::Cylinder {
                radius: 0.05,
                half_height: 0.1,
            },
            0.0,
            0.0,
            0.0,
        );
        let t = c.ray_hit(&Point3::new(-1.0, 0.0, 0.1), &Vector3::x()).unwrap();
        assert!((t - 0.95).abs() < 1e-12);
        assert!(c.ray_hit(&Point3::new(-1.0, 0.2, 0.1), &Vector3::x()).is_none());
        assert!((c.surface_distance(&Point3::new(0.0, 0.0, 0.3)) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn empty_requests() {
        assert!(synthetic_table_scene(0, 1).0.is_empty());
        let s = SyntheticSettings {
            table_visible: false,
            ..Default::default()
        };
        assert!(synthetic_scene(100, &[], &s, 1).is_empty());
    }
}

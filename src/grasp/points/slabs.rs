//! Steps 3 and 5 of stage 3 for one object: the slabs through the centre and their hulls, the
//! pair of points of each, the gripper check, and the centre shifts toward the top
//! ([`ObjectSlabs`], [`grasp_points_with`], [`grasp_points`]).

use crate::geometry::hull::convex_hull_2d;
use crate::grasp::collision::{CollisionSettings, ObstacleSet};
use crate::grasp::gripper::GripperSpec;
use crate::grasp::plan::{BoundingBox, InfeasibleReason};
use crate::grasp::points::bbox::{plane_basis, table_aligned_bbox};
use crate::grasp::points::edge::{is_supported, measure_edges, pick_edge};
use crate::grasp::points::top_plane::fit_top_plane;
use crate::grasp::points::trace::{EdgeRule, EdgeTrace, PointsTrace, SlabTrace};
use crate::grasp::points::{GraspPoints, PointsSettings};
use crate::grasp::pose::{AxisFrame, OpeningsChecker, PlannerHands};
use crate::math::{Point2, Point3, UnitQuat, Vector3, any_orthogonal};
use crate::segment::plane::Plane;
use rayon::prelude::*;

/// Everything stage 3 needs to know about the hand and its checks.
struct Checker<'a> {
    gripper: &'a GripperSpec,
    collision: &'a CollisionSettings,
    /// The grasped object's voxel points, none foreign (the other objects are stage 4's: the check
    /// asks whether the points allow a grasp of this object at all, not whether the scene allows
    /// it).
    own_points: Vec<(Point3, bool)>,
    /// The table, when known: a roll whose hand reaches into it is no potential grasp.
    table: Option<Plane>,
    up: Vector3,
    /// The check rolls in the order they are tried: nearest to "from above" (0°) first.
    rolls: Vec<f64>,
}

impl Checker<'_> {
    /// The first check roll (degrees) at which the hand fits the object's own points and the
    /// table, if any (the rolls are tried nearest to "from above" first).
    fn fits(&self, p1: &Point3, p2: &Point3, width: f64) -> Option<f64> {
        if width > self.gripper.max_opening_m {
            return None;
        }
        let frame = AxisFrame::new(p1, p2, &self.up)?;
        // The hand at the same openings and with the same collision model as the sweep of stage 4
        // (one model for both stages); the points are put in the axis frame once, each roll is
        // then a 2D rotation per point.
        let hands = PlannerHands::new(self.gripper, width, self.collision);
        let checker = OpeningsChecker::from_points(
            &hands,
            frame,
            &self.own_points,
            self.table.as_ref(),
            self.collision,
        );
        // The rolls alternate sides (0, -5, 5, -10, ...): one hint per side.
        self.first_fit(&checker)
    }

    /// Every check roll (degrees, in the order tried) and whether the hand fits there (for the
    /// trace: the same checks [`Checker::fits`] stops at the first of).
    fn every_roll(&self, p1: &Point3, p2: &Point3, width: f64) -> Vec<(f64, bool)> {
        let fits = width <= self.gripper.max_opening_m;
        let frame = AxisFrame::new(p1, p2, &self.up).filter(|_| fits);
        let Some(frame) = frame else {
            return self.rolls.iter().map(|r| (*r, false)).collect();
        };
        let hands = PlannerHands::new(self.gripper, width, self.collision);
        let checker = OpeningsChecker::from_points(
            &hands,
            frame,
            &self.own_points,
            self.table.as_ref(),
            self.collision,
        );
        self.rolls
            .iter()
            .map(|r| (*r, checker.fit_hinted(r.to_radians(), &mut Vec::new()).is_some()))
            .collect()
    }

    /// The first roll of `self.rolls` at which `checker` finds the hand free.
    fn first_fit(&self, checker: &OpeningsChecker<'_>) -> Option<f64> {
        let (mut below, mut above) = (Vec::new(), Vec::new());
        self.rolls.iter().copied().find(|r| {
            let recent = if *r < 0.0 { &mut below } else { &mut above };
            checker.fit_hinted(r.to_radians(), recent).is_some()
        })
    }
}

/// Stage 3 for one object whose points are also in `obstacles` under the label `own` (as the
/// planner does it: one obstacle set for the whole scene). See the module docs for the method.
/// The same as `ObjectSlabs::new` then `ObjectSlabs::grasp_points`.
#[allow(clippy::too_many_arguments)]
pub fn grasp_points_with(
    points: &[Point3],
    up: &Vector3,
    table: Option<&Plane>,
    gripper: &GripperSpec,
    settings: &PointsSettings,
    collision: &CollisionSettings,
    obstacles: &ObstacleSet,
    own: Option<u32>,
) -> GraspPoints {
    match ObjectSlabs::new(points, up, table, settings) {
        Ok(slabs) => slabs.grasp_points(table, gripper, settings, collision, obstacles, own),
        Err(degenerate) => *degenerate,
    }
}

/// The part of stage 3 for one object that needs no obstacles (steps 1 and 2 of the module docs,
/// and the points ordered by height over the centre for the slabs of step 3), so that the planner
/// can compute it while the scene's obstacle set is built.
#[derive(Debug, Clone)]
pub(crate) struct ObjectSlabs {
    /// Up, unit length (cloud frame).
    up: Vector3,
    bbox: BoundingBox,
    /// The box centre c, cloud frame, metres.
    centre: Point3,
    top_plane: Option<Plane>,
    /// The cutting normal n (the top plane's, else up) and an in-plane basis.
    n: Vector3,
    e1: Vector3,
    e2: Vector3,
    /// Height above c along n (metres) and in-plane coordinates of every finite point, ascending
    /// in height.
    rows: Vec<(f64, Point2)>,
    /// Distance from c to the top along n, metres (at least 0 when used).
    top_dist: f64,
}

impl ObjectSlabs {
    /// Steps 1 and 2 for `points` (cloud frame, metres) with `up` (any length; +z when zero or not
    /// finite). `Err` holds the degenerate result when the points have no bounding box (none
    /// finite).
    pub(crate) fn new(
        points: &[Point3],
        up: &Vector3,
        table: Option<&Plane>,
        settings: &PointsSettings,
    ) -> Result<ObjectSlabs, Box<GraspPoints>> {
        let up = up
            .try_normalize(1e-12)
            .filter(|u| u.iter().all(|v| v.is_finite()))
            .unwrap_or_else(Vector3::z);
        let finite: Vec<Point3> = points
            .iter()
            .filter(|p| p.coords.iter().all(|v| v.is_finite()))
            .copied()
            .collect();
        let Some(bbox) = table_aligned_bbox(&finite, &up, table, settings) else {
            return Err(Box::new(degenerate(
                Point3::origin(),
                &up,
                None,
                up,
                empty_bbox(),
            )));
        };
        let c = bbox.centre;
        let top_plane = fit_top_plane(&finite, &up, settings);
        let n = top_plane.map(|t| t.normal).unwrap_or(up);
        let (e1, e2) = plane_basis(&n);
        // Height above c along n and in-plane coordinates of every point, sorted by height so that
        // each slab is a contiguous range.
        let mut rows: Vec<(f64, Point2)> = finite
            .iter()
            .map(|p| {
                let q = p - c;
                (n.dot(&q), Point2::new(e1.dot(&q), e2.dot(&q)))
            })
            .collect();
        rows.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        let top_dist = match &top_plane {
            Some(t) => -t.signed_distance(&c),
            None => rows.last().map(|r| r.0).unwrap_or(0.0),
        };
        Ok(ObjectSlabs {
            up,
            bbox,
            centre: c,
            top_plane,
            n,
            e1,
            e2,
            rows,
            top_dist,
        })
    }

    /// Steps 3 to 5 (the slabs, their hulls and edges, the gripper checks and the centre shifts)
    /// for the object, whose points are also in `obstacles` under the label `own`; `table` and
    /// `settings` as given to [`ObjectSlabs::new`].
    pub(crate) fn grasp_points(
        &self,
        table: Option<&Plane>,
        gripper: &GripperSpec,
        settings: &PointsSettings,
        collision: &CollisionSettings,
        obstacles: &ObstacleSet,
        own: Option<u32>,
    ) -> GraspPoints {
        let ObjectSlabs {
            up,
            bbox,
            centre: c,
            top_plane,
            n,
            e1,
            e2,
            rows: _,
            top_dist,
        } = *self;
        let step = settings.shift_step_m;
        let n_shifts = ((top_dist.max(0.0) / step + 1e-9).floor() as usize).min(settings.max_shifts);
        let checker = self.checker(table, gripper, collision, obstacles, own, settings);
        // One centre shift: the slab, its hull, the edge, the pair and the hand check (None when
        // the slab is too thin or gives no usable edge).
        let at_shift = |k: usize| -> Option<GraspPoints> {
            let s = k as f64 * step;
            let cut = self.cut(s, settings)?;
            let pick = pick_edge(&cut.hull, &cut.support, settings)?;
            let ck = c + n * s;
            let p1 = ck + e1 * pick.foot.x + e2 * pick.foot.y;
            let p2 = Point3::from(ck.coords * 2.0 - p1.coords);
            let width = (p2 - p1).norm();
            if width < settings.min_width_m {
                return None;
            }
            let fit = checker.fits(&p1, &p2, width);
            Some(GraspPoints {
                bbox,
                centre: c,
                top_plane,
                cut_normal: n,
                hull: cut.hull.iter().map(|h| ck + e1 * h.x + e2 * h.y).collect(),
                p1,
                p2,
                axis: (p2 - p1) / width,
                width_m: width,
                centre_shift_m: s,
                check_roll_deg: fit,
                n_slab_points: cut.slab.len(),
                reason: None,
            })
        };
        // The shifts are tried in order, in batches run in parallel; the first that fits wins, so
        // the answer does not depend on the thread count. The first batch has one shift per thread
        // (most objects fit at once); later ones double in size up to four shifts per thread: an
        // object that needs many shifts (or fits at none, as a too wide one) pays for a few
        // synchronisations instead of one per thread's worth of shifts, and a batch computes fewer
        // than four shifts per thread beyond the winner. (Unbounded doubling computed up to as many
        // shifts beyond the winner as before it: on the paper's scene 5, 92 shifts where 57 decide.)
        let threads = rayon::current_num_threads().max(1);
        let mut batch = threads;
        let mut first: Option<GraspPoints> = None;
        let mut k0 = 0;
        while k0 <= n_shifts {
            let k1 = (k0 + batch).min(n_shifts + 1);
            batch = (batch * 2).min(4 * threads);
            let results: Vec<Option<GraspPoints>> = (k0..k1).into_par_iter().map(at_shift).collect();
            for result in results.into_iter().flatten() {
                if result.check_roll_deg.is_some() {
                    return result;
                }
                if first.is_none() {
                    first = Some(result);
                }
            }
            k0 = k1;
        }
        match first {
            Some(mut g) => {
                g.reason = Some(if g.width_m > gripper.max_opening_m {
                    InfeasibleReason::TooWide
                } else {
                    InfeasibleReason::NoGripperFit
                });
                g
            }
            None => degenerate(c, &up, top_plane, n, bbox),
        }
    }
}

/// The cutting slab of one centre shift in the plane's 2D coordinates (centre at the origin).
struct Cut {
    /// The points of the slab.
    slab: Vec<Point2>,
    /// Their convex hull (counter-clockwise).
    hull: Vec<Point2>,
    /// The points of the thicker band that decides whether an edge lies on seen surface.
    support: Vec<Point2>,
}

impl ObjectSlabs {
    /// The gripper check of this object (its own points from `obstacles` under `own`).
    fn checker<'a>(
        &self,
        table: Option<&Plane>,
        gripper: &'a GripperSpec,
        collision: &'a CollisionSettings,
        obstacles: &ObstacleSet,
        own: Option<u32>,
        settings: &PointsSettings,
    ) -> Checker<'a> {
        Checker {
            gripper,
            collision,
            own_points: obstacles
                .points()
                .iter()
                .zip(obstacles.labels())
                .filter(|(_, l)| Some(**l) == own)
                .map(|(p, _)| (*p, false))
                .collect(),
            table: table.copied(),
            up: self.up,
            rolls: {
                let mut rolls = settings.check_rolls_deg.clone();
                rolls.sort_by(|a, b| a.abs().total_cmp(&b.abs()).then(a.total_cmp(b)));
                rolls
            },
        }
    }

    /// The slab `s` metres above c along the cutting normal, its hull and the support band; `None`
    /// when the slab holds fewer than `min_slab_points` (at least 2).
    fn cut(&self, s: f64, settings: &PointsSettings) -> Option<Cut> {
        let rows = &self.rows;
        let half = settings.slab_thickness_m / 2.0;
        let lo = rows.partition_point(|r| r.0 < s - half);
        let hi = rows.partition_point(|r| r.0 <= s + half);
        if hi - lo < settings.min_slab_points.max(2) {
            return None;
        }
        let slab: Vec<Point2> = rows[lo..hi].iter().map(|r| r.1).collect();
        let hull: Vec<Point2> = convex_hull_2d(&slab).into_iter().map(|i| slab[i]).collect();
        // Whether an edge lies on seen surface is judged on a thicker band than the slab: a face
        // seen at a slant is sampled in sparse rows that a thin slab may catch only in part.
        let band = settings.edge_support_band_m.max(settings.slab_thickness_m) / 2.0;
        let (blo, bhi) = (
            rows.partition_point(|r| r.0 < s - band),
            rows.partition_point(|r| r.0 <= s + band),
        );
        let support: Vec<Point2> = rows[blo..bhi].iter().map(|r| r.1).collect();
        Some(Cut { slab, hull, support })
    }

    /// What stage 3 computed at the shift of `result` (as [`ObjectSlabs::grasp_points`] returned
    /// it for this object with the same arguments), step by step: see [`PointsTrace`].
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn trace(
        &self,
        result: &GraspPoints,
        table: Option<&Plane>,
        gripper: &GripperSpec,
        settings: &PointsSettings,
        collision: &CollisionSettings,
        obstacles: &ObstacleSet,
        own: Option<u32>,
    ) -> PointsTrace {
        let (c, n, e1, e2) = (self.centre, self.n, self.e1, self.e2);
        let to3 = |ck: Point3, q: &Point2| ck + e1 * q.x + e2 * q.y;
        let checker = self.checker(table, gripper, collision, obstacles, own, settings);
        let slab = (!result.hull.is_empty() || result.reason != Some(InfeasibleReason::DegenerateObject))
            .then(|| {
                let s = result.centre_shift_m;
                let ck = c + n * s;
                let cut = self.cut(s, settings)?;
                let mut edges: Vec<EdgeTrace> = measure_edges(&cut.hull)
                    .into_iter()
                    .map(|m| {
                        let (d, foot) = m.used(settings);
                        EdgeTrace {
                            edge: m.edge,
                            a: to3(ck, &m.a),
                            b: to3(ck, &m.b),
                            line_distance_m: m.line_distance_m,
                            segment_distance_m: m.segment_distance_m,
                            used_distance_m: d,
                            foot: to3(ck, &foot),
                            inner: m.inner,
                            supported: is_supported(&m, &cut.support, settings),
                        }
                    })
                    .collect();
                edges.sort_by(|x, y| {
                    x.used_distance_m
                        .total_cmp(&y.used_distance_m)
                        .then(x.edge.cmp(&y.edge))
                });
                let picked = pick_edge(&cut.hull, &cut.support, settings).map(|p| p.edge);
                Some(SlabTrace {
                    shift_m: s,
                    shifted_centre: ck,
                    slab: cut.slab.iter().map(|q| to3(ck, q)).collect(),
                    hull: cut.hull.iter().map(|q| to3(ck, q)).collect(),
                    edges,
                    picked,
                    rolls: checker.every_roll(&result.p1, &result.p2, result.width_m),
                })
            })
            .flatten();
        PointsTrace {
            centre: c,
            cut_normal: n,
            top_plane: self.top_plane,
            bbox: self.bbox,
            settings_rule: EdgeRule::of(settings),
            slab,
        }
    }
}

/// Stage 3 for a lone object: builds the object's own obstacle set, then [`grasp_points_with`].
pub fn grasp_points(
    points: &[Point3],
    up: &Vector3,
    table: Option<&Plane>,
    gripper: &GripperSpec,
    settings: &PointsSettings,
    collision: &CollisionSettings,
) -> GraspPoints {
    let obstacles = ObstacleSet::new([(0u32, points)], collision);
    grasp_points_with(
        points,
        up,
        table,
        gripper,
        settings,
        collision,
        &obstacles,
        Some(0),
    )
}

fn empty_bbox() -> BoundingBox {
    BoundingBox {
        centre: Point3::origin(),
        half_extents: Vector3::zeros(),
        rotation: UnitQuat::identity(),
    }
}

fn degenerate(
    c: Point3,
    up: &Vector3,
    top_plane: Option<Plane>,
    n: Vector3,
    bbox: BoundingBox,
) -> GraspPoints {
    GraspPoints {
        bbox,
        centre: c,
        top_plane,
        cut_normal: n,
        hull: Vec::new(),
        p1: c,
        p2: c,
        axis: any_orthogonal(up),
        width_m: 0.0,
        centre_shift_m: 0.0,
        check_roll_deg: None,
        n_slab_points: 0,
        reason: Some(InfeasibleReason::DegenerateObject),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Points on the surface of an upright box of half extents `h` standing on the table at `c`,
    /// turned by `yaw` about z, every `step` metres.
    fn box_surface(c: Point2, h: Vector3, yaw: f64, step: f64) -> Vec<Point3> {
        let (sy, cy) = yaw.sin_cos();
        let n = |half: f64| ((2.0 * half / step).ceil() as usize).max(1);
        let mut out = Vec::new();
        let mut push = |x: f64, y: f64, z: f64| {
            out.push(Point3::new(c.x + cy * x - sy * y, c.y + sy * x + cy * y, z));
        };
        let (nx, ny, nz) = (n(h.x), n(h.y), n(h.z));
        for i in 0..=nx {
            for j in 0..=ny {
                let (x, y) = (
                    -h.x + 2.0 * h.x * i as f64 / nx as f64,
                    -h.y + 2.0 * h.y * j as f64 / ny as f64,
                );
                push(x, y, 2.0 * h.z);
            }
            for k in 0..=nz {
                let (x, z) = (
                    -h.x + 2.0 * h.x * i as f64 / nx as f64,
                    2.0 * h.z * k as f64 / nz as f64,
                );
                push(x, -h.y, z);
                push(x, h.y, z);
            }
        }
        for j in 0..=ny {
            for k in 0..=nz {
                let (y, z) = (
                    -h.y + 2.0 * h.y * j as f64 / ny as f64,
                    2.0 * h.z * k as f64 / nz as f64,
                );
                push(-h.x, y, z);
                push(h.x, y, z);
            }
        }
        out
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(48))]
        /// Stage 3's gripper check and stage 4's sweep are one collision model: for the object's
        /// own points and the table, a roll passes the check exactly when the sweep finds it free.
        #[test]
        fn gripper_check_and_sweep_agree_on_every_roll(
            hx in 0.01f64..0.06, hy in 0.01f64..0.05, hz in 0.02f64..0.09,
            yaw in -3.2f64..3.2, height in 0.1f64..0.95, shift in -0.02f64..0.02,
            axis_turn in -0.3f64..0.3,
        ) {
            use crate::grasp::collision::ObstacleSet;
            use crate::grasp::pose::{PlannerHands, PoseSettings, sweep};
            let gripper = GripperSpec::default_hand();
            let collision = CollisionSettings::default();
            let pts = box_surface(Point2::new(0.1, 0.0), Vector3::new(hx, hy, hz), yaw, 0.004);
            let obstacles = ObstacleSet::new([(0u32, pts.as_slice())], &collision);
            let table = Plane { normal: Vector3::z(), offset: 0.0 };
            // A grasp across the box's y extent (turned a little), at some height, off-centre.
            let (sy, cy) = (yaw + axis_turn).sin_cos();
            let across = Vector3::new(-sy, cy, 0.0);
            let centre = Point3::new(0.1 + shift * cy, shift * sy, 2.0 * hz * height);
            let p1 = centre - across * hy;
            let p2 = centre + across * hy;
            let width = 2.0 * hy;
            let pose = PoseSettings::default();
            let frame = AxisFrame::new(&p1, &p2, &Vector3::z()).unwrap();
            let hands = PlannerHands::new(&gripper, width, &collision);
            let swept = sweep(&frame, &hands, &obstacles, Some(0), Some(&table), &pose);
            for (roll, free) in swept.rolls_deg.iter().zip(&swept.free) {
                let checker = Checker {
                    gripper: &gripper,
                    collision: &collision,
                    own_points: obstacles.points().iter().map(|p| (*p, false)).collect(),
                    table: Some(table),
                    up: Vector3::z(),
                    rolls: vec![*roll],
                };
                proptest::prop_assert_eq!(checker.fits(&p1, &p2, width).is_some(), *free, "roll {}", roll);
            }
        }
    }
}

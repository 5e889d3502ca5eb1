//! The planner's stages 3-4 and the planner as a whole on synthetic single-view clouds: boxes and
//! cylinders standing on a table, scanned by rays from one viewpoint (only what it sees), with
//! range noise and outliers (a small generator below, independent of the crate's own synthetic
//! scenes).

mod common;

use graspsim::cloud::PointCloud;
use graspsim::geometry::hull::{convex_hull_2d, cross2};
use graspsim::grasp::collision::CollisionSettings;
use graspsim::grasp::planner::{
    CentroidAxisPlanner, GraspPlanner, PaperPlanner, PlannerSettings, plan_to_json,
};
use graspsim::grasp::points::{PointsSettings, grasp_points};
use graspsim::grasp::{GraspPlan, GripperSpec, InfeasibleReason, ObjectPlan};
use graspsim::math::{Iso3, Point2, Point3, UnitQuat, Vector3};
use graspsim::segment::plane::Plane;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A solid standing on the table z = 0.
#[derive(Debug, Clone, Copy)]
enum Solid {
    /// Centre (x, y) of the footprint, yaw about z, half extents.
    Box { x: f64, y: f64, yaw: f64, half: Vector3 },
    /// Centre (x, y) of the footprint, radius, height.
    Cylinder { x: f64, y: f64, r: f64, h: f64 },
}

impl Solid {
    fn centre_xy(&self) -> Point2 {
        match *self {
            Solid::Box { x, y, .. } | Solid::Cylinder { x, y, .. } => Point2::new(x, y),
        }
    }

    /// Distance along the ray `o + t d` (unit `d`) to the first hit, t > 0.
    fn ray_hit(&self, o: &Point3, d: &Vector3) -> Option<f64> {
        match *self {
            Solid::Box { x, y, yaw, half } => {
                let pose = Iso3::new(Vector3::new(x, y, half.z), Vector3::z() * yaw);
                let (lo, ld) = (pose.inverse_transform_point(o), pose.inverse_transform_vector(d));
                let (mut t0, mut t1) = (1e-9f64, f64::INFINITY);
                for k in 0..3 {
                    if ld[k].abs() < 1e-15 {
                        if lo[k].abs() > half[k] {
                            return None;
                        }
                        continue;
                    }
                    let (a, b) = ((-half[k] - lo[k]) / ld[k], (half[k] - lo[k]) / ld[k]);
                    t0 = t0.max(a.min(b));
                    t1 = t1.min(a.max(b));
                }
                (t0 <= t1).then_some(t0)
            }
            Solid::Cylinder { x, y, r, h } => {
                let (ox, oy) = (o.x - x, o.y - y);
                let mut best = f64::INFINITY;
                let a = d.x * d.x + d.y * d.y;
                let b = 2.0 * (ox * d.x + oy * d.y);
                let disc = b * b - 4.0 * a * (ox * ox + oy * oy - r * r);
                if a > 1e-15 && disc >= 0.0 {
                    let t = (-b - disc.sqrt()) / (2.0 * a);
                    let z = o.z + t * d.z;
                    if t > 0.0 && (0.0..=h).contains(&z) {
                        best = t;
                    }
                }
                if d.z.abs() > 1e-15 {
                    let t = (h - o.z) / d.z;
                    if t > 0.0 && (ox + t * d.x).hypot(oy + t * d.y) <= r {
                        best = best.min(t);
                    }
                }
                best.is_finite().then_some(best)
            }
        }
    }
}

/// A single-view scan of `solids` on a table of half size `table_half`: a regular grid of rays
/// from `vp` toward the origin (about 2 mm apart on the scene), the nearest hit per ray, range
/// noise `sigma` along the ray, and a fraction of uniform outliers above the table.
fn scene(solids: &[Solid], vp: Point3, table_half: f64, sigma: f64, outliers: f64, seed: u64) -> PointCloud {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0, sigma).unwrap();
    let forward = (Point3::origin() - vp).normalize();
    let right = forward.cross(&Vector3::z()).normalize();
    let up = right.cross(&forward);
    let step = 0.002 / (Point3::origin() - vp).norm();
    let half_angle = ((table_half + 0.05) / (Point3::origin() - vp).norm()).atan();
    let n = (half_angle / step) as i64;
    let mut pts = Vec::new();
    for i in -n..=n {
        for j in -n..=n {
            let (pan, tilt) = (i as f64 * step, j as f64 * step);
            let d = (forward + right * pan.tan() + up * tilt.tan()).normalize();
            let mut best = solids
                .iter()
                .filter_map(|s| s.ray_hit(&vp, &d))
                .fold(f64::INFINITY, f64::min);
            if d.z < 0.0 {
                let t = -vp.z / d.z;
                let p = vp + d * t;
                if p.x.abs() <= table_half && p.y.abs() <= table_half {
                    best = best.min(t);
                }
            }
            if best.is_finite() {
                pts.push(vp + d * (best + noise.sample(&mut rng)));
            }
        }
    }
    let n_out = (pts.len() as f64 * outliers) as usize;
    for _ in 0..n_out {
        pts.push(Point3::new(
            rng.random_range(-table_half..table_half),
            rng.random_range(-table_half..table_half),
            rng.random_range(0.0..0.3),
        ));
    }
    let mut cloud = PointCloud::from_points(pts);
    cloud.viewpoint = Some(vp);
    cloud
}

fn viewpoint() -> Point3 {
    Point3::new(0.05, -0.55, 0.6)
}

fn single(solid: Solid, seed: u64) -> PointCloud {
    scene(&[solid], viewpoint(), 0.2, 0.001, 0.002, seed)
}

/// The plan of the planner with the edge rule before issue 23 ([`former_rule`]): the geometric
/// expectations of these tests (the narrow side of a box, the diameter of a cylinder) are that
/// rule's; the paper's rule, the default, is tested by `the_papers_rule_takes_the_nearest_hull_line`.
fn plan(cloud: &PointCloud) -> GraspPlan {
    former_rule()
        .plan(cloud, &GripperSpec::default_hand())
        .expect("plans")
}

/// The object whose centre is nearest (top view) to `xy`.
fn object_at(plan: &GraspPlan, xy: Point2) -> &ObjectPlan {
    plan.objects
        .iter()
        .min_by(|a, b| {
            let d = |o: &ObjectPlan| (Point2::new(o.centre.x, o.centre.y) - xy).norm();
            d(a).total_cmp(&d(b))
        })
        .expect("an object")
}

/// Top-view distance from `xy` to the line through p1 along the grasp axis, metres.
fn line_offset(o: &ObjectPlan, xy: Point2) -> f64 {
    let a = nalgebra::Vector2::new(o.grasp.axis.x, o.grasp.axis.y).normalize();
    let w = xy - Point2::new(o.grasp.p1.x, o.grasp.p1.y);
    (a.x * w.y - a.y * w.x).abs()
}

fn angle_deg(a: &Vector3, b: &Vector3) -> f64 {
    a.normalize()
        .dot(&b.normalize())
        .abs()
        .clamp(0.0, 1.0)
        .acos()
        .to_degrees()
}

/// The planner with the edge rule before issue 23: `pick_edge`'s three departures from Equ. 2
/// (supported edges only, inner edges first, distance to the segment) switched on.
fn former_rule() -> PaperPlanner {
    let mut s = PlannerSettings::default();
    s.points.require_supported_edges = true;
    s.points.prefer_inner_edges = true;
    s.points.edge_distance_to_segment = true;
    PaperPlanner::new(s)
}

/// The boxes of `box_grasp_is_across_the_narrow_side_through_the_centre`: half extents, yaw,
/// seed.
const BOXES: [(f64, f64, f64, f64, u64); 5] = [
    (0.03, 0.045, 0.05, 0.8, 1),
    (0.05, 0.025, 0.04, -0.6, 2),
    (0.035, 0.03, 0.09, 1.1, 3), // tall: grasped laterally at mid-height
    (0.06, 0.02, 0.03, 0.0, 4),
    (0.025, 0.04, 0.06, -1.0, 5),
];

#[test]
fn the_papers_rule_takes_the_nearest_hull_line() {
    // The default (the paper's Equ. 2 over every hull line): p1 is the foot of the shortest
    // normal from the (shifted) centre on the reported slab's hull lines, whichever line that is
    // (on these views often the chord across the unseen back, see docs/fidelity.md).
    let mut checked = 0;
    for (hx, hy, hz, yaw, seed) in BOXES {
        let solid = Solid::Box {
            x: 0.02,
            y: 0.01,
            yaw,
            half: Vector3::new(hx, hy, hz),
        };
        let p = PaperPlanner::default()
            .plan(&single(solid, seed), &GripperSpec::default_hand())
            .expect("plans");
        assert_eq!(p.objects.len(), 1);
        let o = &p.objects[0];
        let g = &o.grasp;
        if o.hull.len() < 3 {
            continue; // no slab gave a pair (a degenerate object): nothing to check
        }
        checked += 1;
        let c = Point3::from((g.p1.coords + g.p2.coords) / 2.0);
        let dmin = (0..o.hull.len())
            .filter_map(|i| {
                let (a, b) = (o.hull[i], o.hull[(i + 1) % o.hull.len()]);
                let dir = (b - a).try_normalize(1e-12)?;
                Some((c - a).cross(&dir).norm())
            })
            .fold(f64::INFINITY, f64::min);
        assert!(
            ((g.p1 - c).norm() - dmin).abs() < 1e-9,
            "seed {seed}: |p1 - c| {} is not the shortest normal distance {dmin}",
            (g.p1 - c).norm()
        );
    }
    assert!(checked >= 3, "only {checked} of the boxes gave a pair of points");
}

#[test]
fn box_grasp_is_across_the_narrow_side_through_the_centre() {
    // With the edge rule before issue 23 (the paper's rule takes the nearest hull line, here often
    // the chord across the unseen back: the test above). One view sees a box's side faces only
    // where they do not face away or graze: the hull of the slab (and so the grasp) can only use
    // the faces it sees. Turned by 35-65° from the view, both side faces are seen; seen head-on
    // (yaw 0) only the front face is, which here is the long side, so the grasp runs across the
    // depth, the narrow way.
    let cases = [
        (Vector3::new(0.03, 0.045, 0.05), 0.8, 1u64),
        (Vector3::new(0.05, 0.025, 0.04), -0.6, 2),
        (Vector3::new(0.035, 0.03, 0.09), 1.1, 3), // tall: grasped laterally at mid-height
        (Vector3::new(0.06, 0.02, 0.03), 0.0, 4),
        (Vector3::new(0.025, 0.04, 0.06), -1.0, 5),
    ];
    for (half, yaw, seed) in cases {
        let solid = Solid::Box {
            x: 0.02,
            y: 0.01,
            yaw,
            half,
        };
        let p = plan(&single(solid, seed));
        assert_eq!(p.objects.len(), 1, "one object for {half:?}");
        let o = &p.objects[0];
        let g = &o.grasp;
        let narrow_local = if half.x < half.y {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let narrow = UnitQuat::from_axis_angle(&Vector3::z_axis(), yaw) * narrow_local;
        let width = 2.0 * half.x.min(half.y);
        assert!(g.feasible, "{half:?}: {:?}", g.reason);
        assert!(
            angle_deg(&g.axis, &narrow) <= 5.0,
            "{half:?}: axis {:?} vs {narrow:?}",
            g.axis
        );
        assert!(
            line_offset(o, solid.centre_xy()) <= 0.005,
            "{half:?}: {} m off",
            line_offset(o, solid.centre_xy())
        );
        assert!(
            (g.width_m - width).abs() <= 0.005,
            "{half:?}: width {} vs {width}",
            g.width_m
        );
        for q in [&g.p1, &g.p2] {
            assert!(
                q.z > 0.0 && q.z < 2.0 * half.z,
                "{half:?}: contact height {}",
                q.z
            );
        }
        assert!(
            (o.centre - Point3::new(0.02, 0.01, half.z)).norm() <= 0.005,
            "{half:?}: centre {:?}",
            o.centre
        );
        if half.z > 0.08 {
            // From above the palm would hit the top (the fingers reach 5 cm), but the hand fits
            // laterally: the check accepts the pair at the centre, and the sweep approaches from
            // the side.
            assert!(
                g.centre_shift_m <= 0.002,
                "a tall box is grasped at mid-height: shift {}",
                g.centre_shift_m
            );
            assert!(
                g.roll_deg.abs() >= 45.0,
                "tall box: roll {} is not lateral",
                g.roll_deg
            );
        }
        // The hand closes along the axis and approaches perpendicular to it.
        assert!((g.tcp.rotation * Vector3::y() - g.axis).norm() < 1e-9);
        assert!(g.approach.dot(&g.axis).abs() < 1e-9);
    }
}

#[test]
fn tall_box_too_deep_for_a_lateral_grasp_is_grasped_near_its_top() {
    // Longer along the approach of a lateral grasp than the fingers are deep (the palm, tcp_to_palm
    // behind the TCP, would hit the near side at every roll), and from above the top is too far
    // above the centre, so the check fails at the centre and c moves up until the hand fits from
    // above (the paper's red points).
    let depth = GripperSpec::default_hand().tcp_to_palm_m();
    let half = Vector3::new(depth + 0.015, 0.0225, depth + 0.025);
    let solid = Solid::Box {
        x: 0.0,
        y: 0.0,
        yaw: 0.3,
        half,
    };
    let p = plan(&single(solid, 11));
    assert_eq!(p.objects.len(), 1);
    let g = &p.objects[0].grasp;
    assert!(g.feasible, "{:?}", g.reason);
    assert!(
        g.centre_shift_m > 0.02 && g.centre_shift_m < 0.07,
        "shift {}",
        g.centre_shift_m
    );
    assert!(g.roll_deg.abs() <= 30.0, "from about above: roll {}", g.roll_deg);
    assert!((g.width_m - 0.045).abs() <= 0.005, "width {}", g.width_m);
}

#[test]
fn a_single_seen_face_gives_no_zero_width_grasp() {
    // Only a flat face (no depth, no top): c lies on it and the mirror has nothing to mirror.
    let pts: Vec<Point3> = (0..=40)
        .flat_map(|i| {
            (0..=50).map(move |k| Point3::new(0.0, -0.04 + 0.002 * i as f64, 0.01 + 0.002 * k as f64))
        })
        .collect();
    let g = GripperSpec::default_hand();
    let s = PointsSettings::default();
    let gp = grasp_points(
        &pts,
        &Vector3::z(),
        Some(&Plane {
            normal: Vector3::z(),
            offset: 0.0,
        }),
        &g,
        &s,
        &CollisionSettings::default(),
    );
    assert_eq!(gp.reason, Some(InfeasibleReason::DegenerateObject), "{gp:?}");
    assert!(gp.width_m < s.min_width_m);
}

#[test]
fn cylinder_grasp_is_horizontal_through_the_axis() {
    for (r, h, seed) in [(0.03, 0.1, 5u64), (0.04, 0.07, 6), (0.02, 0.14, 7)] {
        let solid = Solid::Cylinder {
            x: -0.03,
            y: 0.02,
            r,
            h,
        };
        let p = plan(&single(solid, seed));
        assert_eq!(p.objects.len(), 1);
        let o = &p.objects[0];
        let g = &o.grasp;
        assert!(g.feasible, "r {r}: {:?}", g.reason);
        assert!(
            angle_deg(&g.axis, &Vector3::z()) >= 85.0,
            "r {r}: axis {:?} not horizontal",
            g.axis
        );
        assert!(
            line_offset(o, solid.centre_xy()) <= 0.005,
            "r {r}: {} m off the axis",
            line_offset(o, solid.centre_xy())
        );
        assert!((g.width_m - 2.0 * r).abs() <= 0.006, "r {r}: width {}", g.width_m);
    }
}

/// Maps a point or vector of a plan made in a moved frame back by `inv`.
fn back(inv: &Iso3, p: &Point3) -> Point3 {
    inv * p
}

#[test]
fn plan_is_invariant_under_rigid_motion_of_the_cloud() {
    // Several noise seeds, so that passing is not the luck of one sample.
    for seed in 11..15 {
        plan_is_invariant_for_seed(seed);
    }
}

fn plan_is_invariant_for_seed(seed: u64) {
    let solid = Solid::Box {
        x: 0.0,
        y: 0.0,
        // Turned 46° from the view, so both side faces are well seen. (At 23° one side face
        // grazes the view: whether its few points reach the slab's hull decides which edge is
        // nearest the centre, and the voxel grid, aligned to each cloud's own frame, samples them
        // differently in the moved frame.)
        yaw: 0.8,
        // 70 mm tall: the hand fits from above with a clear margin, so the discrete outcome of
        // the gripper check (fit here, or a shift) is not decided by a millimetre of noise.
        half: Vector3::new(0.03, 0.045, 0.035),
    };
    let cloud = single(solid, seed);
    let moved_by = Iso3::new(Vector3::new(0.7, -0.3, 1.2), Vector3::new(0.4, -0.3, 0.9));
    let mut moved = cloud.clone();
    moved.transform(&moved_by);
    let (a, b) = (plan(&cloud), plan(&moved));
    assert_eq!(a.objects.len(), 1);
    assert_eq!(b.objects.len(), 1);
    let inv = moved_by.inverse();
    let ta = a.table.unwrap();
    let tb = b.table.unwrap();
    let tilt = angle_deg(&ta.normal, &(inv.rotation * tb.normal));
    assert!(
        tilt < 0.5,
        "the table moves with the cloud: {:?} vs {:?} ({tilt}°)",
        ta.normal,
        inv.rotation * tb.normal
    );
    let (ga, gb) = (&a.objects[0].grasp, &b.objects[0].grasp);
    assert_eq!(ga.feasible, gb.feasible);
    assert!(
        angle_deg(&ga.axis, &(inv.rotation * gb.axis)) <= 3.0,
        "{ga:?}\n{gb:?}\n{:?} {:?}",
        a.objects[0].centre,
        back(&inv, &b.objects[0].centre)
    );
    // The contacts may swap sides (p1 is whichever seen face is nearer); compare the pair.
    let (b1, b2) = (back(&inv, &gb.p1), back(&inv, &gb.p2));
    let d = ((ga.p1 - b1).norm() + (ga.p2 - b2).norm()).min((ga.p1 - b2).norm() + (ga.p2 - b1).norm());
    assert!(d <= 0.008, "contacts differ by {d} m");
    assert!((ga.width_m - gb.width_m).abs() <= 0.003);
    assert!((ga.centre_shift_m - gb.centre_shift_m).abs() <= 0.004);
    assert!((a.objects[0].centre - back(&inv, &b.objects[0].centre)).norm() <= 0.003);
    let approach_b = inv.rotation * gb.approach;
    assert!(
        angle_deg(&ga.approach, &approach_b) <= 10.0,
        "approach {:?} vs {:?}: roll {} in {:?} vs {} in {:?}",
        ga.approach,
        approach_b,
        ga.roll_deg,
        ga.free_range_deg,
        gb.roll_deg,
        gb.free_range_deg
    );
}

#[test]
fn neighbour_pushes_the_roll_away_and_a_low_object_forbids_horizontal_rolls() {
    // Target: narrow along y (its wide front face is seen), so the axis runs along y and the roll
    // turns the hand in the x-z plane; the neighbour stands at +x, 20 mm away.
    let target = Solid::Box {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
        half: Vector3::new(0.045, 0.025, 0.025),
    };
    let obstacle = Solid::Box {
        x: 0.095,
        y: 0.0,
        yaw: 0.0,
        half: Vector3::new(0.03, 0.06, 0.12),
    };
    let alone = plan(&scene(&[target], viewpoint(), 0.25, 0.001, 0.002, 21));
    let beside = plan(&scene(&[target, obstacle], viewpoint(), 0.25, 0.001, 0.002, 21));
    assert_eq!(beside.objects.len(), 2);
    let (a, b) = (
        object_at(&alone, Point2::origin()),
        object_at(&beside, Point2::origin()),
    );
    assert!(
        a.grasp.feasible && b.grasp.feasible,
        "{:?} {:?}",
        a.grasp.reason,
        b.grasp.reason
    );
    assert!(angle_deg(&a.grasp.axis, &Vector3::y()) < 5.0 && angle_deg(&b.grasp.axis, &Vector3::y()) < 5.0);
    let (ra, rb) = (a.grasp.free_range_deg.unwrap(), b.grasp.free_range_deg.unwrap());
    assert!(
        rb.1 - rb.0 < ra.1 - ra.0,
        "the neighbour narrows the free range: {ra:?} → {rb:?}"
    );
    assert!(
        (a.grasp.roll_deg - b.grasp.roll_deg).abs() >= 10.0,
        "roll {} → {} ({ra:?} → {rb:?})",
        a.grasp.roll_deg,
        b.grasp.roll_deg
    );
    // The hand body lies behind the TCP (−approach): it must turn away from the neighbour (+x).
    let toward = Vector3::x();
    assert!(
        (-b.grasp.approach).dot(&toward) < (-a.grasp.approach).dot(&toward) - 0.1,
        "approach {:?} → {:?}",
        a.grasp.approach,
        b.grasp.approach
    );
    // A low object: the palm hangs below the TCP at ±90°, so the table cuts the range short.
    assert!(
        ra.0 > -90.0 && ra.1 < 90.0,
        "a 5 cm box cannot be taken horizontally: {ra:?}"
    );
    // A tall slim one fits laterally at its centre, so it is grasped there (no shift) from the
    // side: from above the palm would hit its top, so the free range leaves out roll 0.
    let depth = GripperSpec::default_hand().tcp_to_palm_m();
    let tall = Solid::Box {
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
        half: Vector3::new(0.02, 0.018, depth + 0.02),
    };
    let t = plan(&single(tall, 22));
    let tg = &t.objects[0].grasp;
    assert!(tg.feasible && tg.centre_shift_m <= 0.002, "{tg:?}");
    let (lo, hi) = tg.free_range_deg.unwrap();
    assert!(lo > 0.0 || hi < 0.0, "from above is blocked: {lo}..{hi}");
    assert!(tg.roll_deg.abs() >= 45.0, "lateral: roll {}", tg.roll_deg);
}

#[test]
fn too_wide_box_keeps_its_grasp_points() {
    // The paper's Manner: wider than the 100 mm opening both ways.
    let solid = Solid::Box {
        x: 0.0,
        y: 0.0,
        yaw: 0.2,
        half: Vector3::new(0.07, 0.08, 0.04),
    };
    let p = plan(&single(solid, 31));
    assert_eq!(p.objects.len(), 1);
    let g = &p.objects[0].grasp;
    assert!(!g.feasible);
    assert_eq!(g.reason, Some(InfeasibleReason::TooWide));
    // Across whichever side face the slab saw: 140 or 160 mm.
    assert!(g.width_m > 0.135 && g.width_m < 0.165, "width {}", g.width_m);
    let box_x = UnitQuat::from_axis_angle(&Vector3::z_axis(), 0.2) * Vector3::x();
    assert!(
        angle_deg(&g.axis, &box_x).min(90.0 - angle_deg(&g.axis, &box_x)) < 5.0,
        "axis {:?}",
        g.axis
    );
    assert!((g.p2 - g.p1).norm() > 0.1 && line_offset(&p.objects[0], Point2::origin()) < 0.005);
    assert_eq!(
        g.centre_shift_m, 0.0,
        "the reported points are the unshifted ones"
    );
    let json = plan_to_json(&p);
    assert_eq!(json["objects"][0]["grasp"]["reason"], "too_wide");
}

#[test]
fn bad_and_degenerate_clouds_give_clear_results() {
    let g = GripperSpec::default_hand();
    let planners: [&dyn GraspPlanner; 2] = [&PaperPlanner::default(), &CentroidAxisPlanner::default()];
    let table_only = scene(&[], viewpoint(), 0.2, 0.001, 0.0, 41);
    for planner in planners {
        assert!(
            planner
                .plan(&PointCloud::default(), &g)
                .unwrap()
                .objects
                .is_empty()
        );
        let one = PointCloud::from_points(vec![Point3::new(0.1, 0.2, 0.3)]);
        assert!(planner.plan(&one, &g).unwrap().objects.is_empty());
        let nan = PointCloud::from_points(vec![Point3::new(f64::NAN, 1.0, f64::INFINITY); 1000]);
        assert!(planner.plan(&nan, &g).unwrap().objects.is_empty());
        let p = planner.plan(&table_only, &g).unwrap();
        assert!(p.objects.is_empty());
        assert!(p.table.expect("the table is found").normal.z > 0.99);
    }
    // NaN points mixed into a real scene change nothing.
    let solid = Solid::Box {
        x: 0.0,
        y: 0.0,
        yaw: 0.3,
        half: Vector3::new(0.03, 0.04, 0.05),
    };
    let clean = single(solid, 42);
    let mut dirty = clean.clone();
    let mut pts = dirty.points.clone();
    for k in (0..pts.len()).step_by(97) {
        pts.insert(k, Point3::new(f64::NAN, 0.0, 0.0));
    }
    dirty = PointCloud {
        points: pts,
        viewpoint: dirty.viewpoint,
        ..PointCloud::default()
    };
    dirty.width = dirty.points.len();
    dirty.height = 1;
    let (a, b) = (plan(&clean), plan(&dirty));
    assert_eq!(a.objects.len(), b.objects.len());
    assert!((a.objects[0].grasp.p1 - b.objects[0].grasp.p1).norm() < 0.003);
}

#[test]
fn ten_million_points_plan_without_trouble() {
    // The same scan repeated with sub-millimetre jitter up to 10 M points (about 240 MB of points;
    // the front end's voxel filter brings it back to scan density).
    let solid = Solid::Box {
        x: 0.0,
        y: 0.0,
        yaw: 0.5,
        half: Vector3::new(0.03, 0.045, 0.05),
    };
    let base = single(solid, 51);
    let n = 10_000_000;
    let mut rng = ChaCha8Rng::seed_from_u64(52);
    let mut pts = Vec::with_capacity(n);
    while pts.len() < n {
        for p in base.points.iter().take(n - pts.len()) {
            let j = Vector3::new(
                rng.random_range(-5e-4..5e-4),
                rng.random_range(-5e-4..5e-4),
                rng.random_range(-5e-4..5e-4),
            );
            pts.push(p + j);
        }
    }
    let mut dense = PointCloud::from_points(pts);
    dense.viewpoint = base.viewpoint;
    let p = plan(&dense);
    assert_eq!(p.objects.len(), 1);
    assert!(p.objects[0].grasp.feasible, "{:?}", p.objects[0].grasp.reason);
    assert!((p.objects[0].grasp.width_m - 0.06).abs() < 0.006);
}

#[test]
fn plans_are_deterministic_and_planners_share_the_front_end() {
    let solids = [
        Solid::Box {
            x: -0.08,
            y: 0.0,
            yaw: 0.2,
            half: Vector3::new(0.03, 0.04, 0.05),
        },
        Solid::Cylinder {
            x: 0.08,
            y: 0.03,
            r: 0.03,
            h: 0.09,
        },
    ];
    let cloud = scene(&solids, viewpoint(), 0.25, 0.001, 0.002, 61);
    let g = GripperSpec::default_hand();
    let (a, b) = (plan(&cloud), plan(&cloud));
    assert_eq!(a.objects, b.objects, "same input, same plan");
    assert_eq!(a.objects.len(), 2);
    // Objects are ordered by distance to the viewpoint.
    let vp = viewpoint();
    assert!((a.objects[0].centre - vp).norm() <= (a.objects[1].centre - vp).norm());
    assert!(a.objects.iter().enumerate().all(|(i, o)| o.id == i));
    let base = CentroidAxisPlanner::default().plan(&cloud, &g).unwrap();
    assert_eq!(base.objects.len(), 2);
    for (x, y) in a.objects.iter().zip(&base.objects) {
        assert_eq!(x.n_points, y.n_points, "identical segmentation");
        assert!((x.centre - y.centre).norm() < 1e-12);
    }
    assert_eq!(CentroidAxisPlanner::default().name(), "centroid_axis");
    assert_eq!(PaperPlanner::default().name(), "paper");
}

#[test]
fn plans_do_not_depend_on_the_thread_count() {
    // The parallel stages (filter, smoothing, stage 3 shifts, objects) gather their results in
    // order: 1, 2 and 5 threads give the same plan, on a synthetic scene and on a real cloud.
    let real = common::real_table_cloud();
    let clouds = [
        graspsim::cloud::synthetic::synthetic_table_scene(120_000, 3).0,
        real,
    ];
    let g = GripperSpec::default_hand();
    for cloud in &clouds {
        let plans: Vec<GraspPlan> = [1, 2, 5]
            .iter()
            .map(|&n| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
                pool.install(|| PaperPlanner::default().plan(cloud, &g).unwrap())
            })
            .collect();
        assert!(!plans[0].objects.is_empty());
        for p in &plans[1..] {
            assert_eq!(p.objects, plans[0].objects);
            assert_eq!(p.table, plans[0].table);
        }
    }
}

#[test]
fn two_boxes_get_labels_one_two_and_three_in_plan_order() {
    let a = Solid::Box {
        x: -0.08,
        y: 0.0,
        yaw: 0.0,
        half: Vector3::new(0.03, 0.04, 0.05),
    };
    let b = Solid::Box {
        x: 0.09,
        y: 0.03,
        yaw: 0.4,
        half: Vector3::new(0.025, 0.05, 0.04),
    };
    let cloud = scene(&[a, b], viewpoint(), 0.2, 0.001, 0.0, 7);
    let planner = PaperPlanner::default();
    let g = GripperSpec::default_hand();
    let (plan, segments) = planner.plan_with_segments(&cloud, &g).unwrap();
    let plain = planner.plan(&cloud, &g).unwrap();
    assert_eq!((&plan.objects, &plan.table), (&plain.objects, &plain.table));
    assert_eq!(plan.objects.len(), 2);
    let segments = segments.expect("the paper planner reports its segmentation");
    // The baseline planner shares the front end: the same objects' points, in its plan's order.
    let (cplan, csegments) = CentroidAxisPlanner::default()
        .plan_with_segments(&cloud, &g)
        .unwrap();
    let csegments = csegments.expect("the centroid planner reports its segmentation");
    let (mut mine, mut theirs) = (segments.objects.clone(), csegments.objects.clone());
    for (k, o) in cplan.objects.iter().enumerate() {
        assert_eq!(
            o.n_points,
            theirs[k].len(),
            "object {k} in the centroid plan's order"
        );
    }
    mine.sort();
    theirs.sort();
    assert_eq!(mine, theirs);
    for (k, o) in plan.objects.iter().enumerate() {
        assert_eq!(
            o.n_points,
            segments.objects[k].len(),
            "object {k} in the plan's order"
        );
    }
    let labels = segments.labels(&cloud);
    assert_eq!(labels.len(), cloud.len());
    // The label of each box is 2 + the index of its object in the plan.
    let label_of = |s: &Solid| {
        let o = object_at(&plan, s.centre_xy());
        2 + o.id as u32
    };
    let (la, lb) = (label_of(&a), label_of(&b));
    assert_eq!([la.min(lb), la.max(lb)], [2, 3]);
    // Ground truth from the geometry: which solid each point lies on (within 3 mm), else table.
    let on = |s: &Solid, p: &Point3| {
        let d = (Point2::new(p.x, p.y) - s.centre_xy()).norm();
        let r = match *s {
            Solid::Box { half, .. } => half.x.hypot(half.y),
            Solid::Cylinder { r, .. } => r,
        };
        p.z > 0.012 && d <= r + 0.003
    };
    let (mut right, mut total) = ([0usize; 3], [0usize; 3]);
    for (p, &l) in cloud.points.iter().zip(&labels) {
        let (k, want) = if on(&a, p) {
            (0, la)
        } else if on(&b, p) {
            (1, lb)
        } else if p.z.abs() < 0.004 {
            (2, 1)
        } else {
            continue;
        };
        total[k] += 1;
        right[k] += usize::from(l == want);
        // Never another part's label: the other box's, or the table's on a box (the table band is
        // the 6 mm margin), or an object's on the table.
        let other = if k == 2 { l >= 2 } else { l >= 1 && l != want };
        assert!(!other, "part {k}: label {l} at {p:?} (expected {want} or 0)");
    }
    // A face seen nearly edge-on is cut off its box by the long-edge filter (the planner's own
    // result, label 0): most of each box still carries its label, the table nearly all.
    for (k, min) in [(0, 0.85), (1, 0.85), (2, 0.95)] {
        let share = right[k] as f64 / total[k] as f64;
        assert!(
            share > min,
            "part {k}: {} of {} labelled right",
            right[k],
            total[k]
        );
    }
}

#[test]
fn plan_json_has_the_documented_shape() {
    let solid = Solid::Box {
        x: 0.0,
        y: 0.0,
        yaw: 0.3,
        half: Vector3::new(0.03, 0.04, 0.05),
    };
    let p = plan(&single(solid, 71));
    let v = plan_to_json(&p);
    let o = &v["objects"][0];
    for k in ["id", "n_points", "centre", "bbox", "grasp", "hull", "top_plane"] {
        assert!(!o[k].is_null(), "objects[0].{k}");
    }
    for k in [
        "p1",
        "p2",
        "axis",
        "tcp",
        "roll_deg",
        "width_m",
        "feasible",
        "reason",
        "approach",
        "free_range_deg",
    ] {
        assert!(o["grasp"].get(k).is_some(), "grasp.{k}");
    }
    assert!(o["grasp"]["reason"].is_null() && o["grasp"]["feasible"] == true);
    let q = &o["grasp"]["tcp"]["quaternion_wxyz"];
    let tcp = p.objects[0].grasp.tcp;
    let wxyz = [tcp.rotation.w, tcp.rotation.i, tcp.rotation.j, tcp.rotation.k];
    for (i, w) in wxyz.iter().enumerate() {
        assert!((q[i].as_f64().unwrap() - w).abs() < 1e-12);
    }
    assert_eq!(o["grasp"]["p1"].as_array().unwrap().len(), 3);
    assert!(v["table"]["normal"].is_array() && v["table"]["offset"].is_number());
    for k in common::TABLE1_STEPS {
        assert!(v["timings_ms"][k].as_f64().unwrap() >= 0.0, "timings_ms.{k}");
    }
    let t = &p.timings_ms;
    assert!(t.overall >= t.filter + t.smooth + t.grasp_points + t.grasp_angle);
    // Partial settings files load (serde defaults).
    let s: PlannerSettings = serde_json::from_str(r#"{"points": {"slab_thickness_m": 0.005}}"#).unwrap();
    assert_eq!(s.points.slab_thickness_m, 0.005);
    assert_eq!(s.pose, Default::default());
}

#[test]
fn plan_figure_shows_hull_centre_and_grasp_points() {
    let solids = [
        Solid::Box {
            x: -0.08,
            y: 0.0,
            yaw: 0.2,
            // Longer along a lateral approach and taller than the fingers are deep: the palm can
            // pass beside it nowhere at its centre.
            half: Vector3::new(
                GripperSpec::default_hand().tcp_to_palm_m() + 0.015,
                0.0225,
                GripperSpec::default_hand().tcp_to_palm_m() + 0.025,
            ),
        },
        Solid::Cylinder {
            x: 0.08,
            y: 0.03,
            r: 0.03,
            h: 0.09,
        },
    ];
    let mut cloud = scene(&solids, viewpoint(), 0.25, 0.001, 0.002, 81);
    cloud.colors = Some(
        cloud
            .points
            .iter()
            .map(|p| [(p.z * 2000.0).min(255.0) as u8, 90, 160])
            .collect(),
    );
    let p = plan(&cloud);
    assert!(
        p.objects.iter().any(|o| o.grasp.centre_shift_m > 0.0),
        "the tall box is shifted"
    );
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plan.png");
    graspsim::plan_figure::draw_plan_figure(&cloud, &p, &GripperSpec::default_hand(), &path).unwrap();
    let img = image::open(&path).unwrap().to_rgb8();
    // The two views side by side, the legend strip under them (two objects: no zoomed views).
    assert_eq!(img.width(), 1600);
    assert!(img.height() > 800 && img.height() < 1000, "{}", img.height());
    let count = |rgb: [u8; 3]| img.pixels().filter(|px| px.0 == rgb).count();
    assert!(count([0, 255, 0]) > 100, "green grasp points");
    assert!(count([255, 255, 0]) > 50, "yellow centres");
    assert!(
        count([255, 0, 0]) > 30,
        "red shifted centre (and its legend entry)"
    );
    // Each object's hull and hand in its own colour: the first blue, the second orange.
    assert!(count([31, 119, 180]) > 100, "the first object's colour");
    assert!(count([255, 127, 14]) > 100, "the second object's colour");
}

/// Random point sets with duplicates and collinear runs.
fn point_sets() -> impl Strategy<Value = Vec<Point2>> {
    let grid = prop::collection::vec((-5i32..5, -5i32..5), 0..60).prop_map(|v| {
        v.into_iter()
            .map(|(x, y)| Point2::new(x as f64 * 0.01, y as f64 * 0.01))
            .collect()
    });
    let free = prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 0..200)
        .prop_map(|v| v.into_iter().map(|(x, y)| Point2::new(x, y)).collect());
    prop_oneof![grid, free]
}

proptest! {
    #[test]
    fn hull_contains_all_points_and_is_convex_ccw(points in point_sets()) {
        let hull = convex_hull_2d(&points);
        prop_assert!(hull.iter().all(|&i| i < points.len()), "hull vertices are input points");
        let mut seen = hull.clone();
        seen.sort_unstable();
        seen.dedup();
        prop_assert_eq!(seen.len(), hull.len(), "no vertex twice");
        let h: Vec<Point2> = hull.iter().map(|&i| points[i]).collect();
        if h.len() >= 3 {
            for k in 0..h.len() {
                let (a, b, c) = (&h[k], &h[(k + 1) % h.len()], &h[(k + 2) % h.len()]);
                prop_assert!(cross2(a, b, c) > 0.0, "strictly convex, counter-clockwise");
            }
            for p in &points {
                for k in 0..h.len() {
                    prop_assert!(cross2(&h[k], &h[(k + 1) % h.len()], p) >= -1e-12, "{:?} outside", p);
                }
            }
        } else if !points.is_empty() {
            // Degenerate: every point lies on the segment (or the single point).
            let (a, b) = (h[0], *h.last().unwrap());
            for p in &points {
                prop_assert!(cross2(&a, &b, p).abs() <= 1e-12);
                let t = (p - a).dot(&(b - a));
                prop_assert!(t >= -1e-12 && t <= (b - a).norm_squared() + 1e-12);
            }
        }
    }
}

/// Points every `step` metres on the closed surface of an upright cylinder (radius `r`, height
/// `h`) standing on the table at (x, y).
#[cfg(feature = "sim")]
fn cylinder_surface(x: f64, y: f64, r: f64, h: f64, step: f64) -> Vec<Point3> {
    let mut out = Vec::new();
    let rings = (h / step).ceil() as usize;
    let around = ((std::f64::consts::TAU * r / step).ceil() as usize).max(8);
    for k in 0..=rings {
        let z = h * k as f64 / rings as f64;
        for a in 0..around {
            let phi = std::f64::consts::TAU * a as f64 / around as f64;
            out.push(Point3::new(x + r * phi.cos(), y + r * phi.sin(), z));
        }
    }
    for ring in 0..(r / step).ceil() as usize {
        let rr = ring as f64 * step;
        let n = ((std::f64::consts::TAU * rr / step).ceil() as usize).max(1);
        for a in 0..n {
            let phi = std::f64::consts::TAU * a as f64 / n as f64;
            out.push(Point3::new(x + rr * phi.cos(), y + rr * phi.sin(), h));
        }
    }
    out
}

/// The hand poses of the paper's Fig. 9 (Cappy grasped at −32.5°, Smoothie at −55°, in the scene
/// where the two stand side by side: scenes/paper/s15.toml) are collision-free for the planner's
/// collision model with the shipped hand: the object, its neighbour and the table, the grasp at the
/// object's optimal height across the line joining the two objects, the hand tilted by the paper's
/// angle away from the neighbour (the paper's sign convention is not stated). The hand of the
/// earlier model (TCP 48 mm in front of the palm) collides at Cappy's angle.
#[test]
#[cfg(feature = "sim")] // the scene file is read by the world layer
fn fig9_angles_are_collision_free_with_the_shipped_hand() {
    use graspsim::grasp::collision::ObstacleSet;
    use graspsim::grasp::pose::{AxisFrame, OpeningsChecker, PlannerHands};
    use graspsim::world::{Models, Scene, Shape};
    let models = Models::load_default().unwrap();
    let scene = Scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s15.toml"),
        &models.library,
        &models.world,
    )
    .unwrap();
    let collision = CollisionSettings::default();
    let table = Plane {
        normal: Vector3::z(),
        offset: 0.0,
    };
    let surfaces: Vec<(String, Point3, f64, Vec<Point3>)> = scene
        .objects
        .iter()
        .map(|o| {
            let Shape::Cylinder { diameter_m, height_m } = o.spec.shape else {
                panic!("s15 holds two cylinders");
            };
            let c = Point3::from(o.pose.translation.vector);
            let r = diameter_m / 2.0;
            (
                o.spec.name.clone(),
                c,
                r,
                cylinder_surface(c.x, c.y, r, height_m, 0.003),
            )
        })
        .collect();
    let labelled: Vec<(u32, &[Point3])> = surfaces
        .iter()
        .enumerate()
        .map(|(i, s)| (i as u32, s.3.as_slice()))
        .collect();
    let obstacles = ObstacleSet::new(labelled, &collision);
    let free_at = |gripper: &GripperSpec, name: &str, angle_deg: f64| -> bool {
        let (i, (_, c, r, _)) = surfaces.iter().enumerate().find(|(_, s)| s.0 == name).unwrap();
        let other = &surfaces[1 - i].1;
        let spec = models.library.get(name).unwrap();
        let centre = Point3::new(c.x, c.y, spec.optimal_grasp.height_m);
        // Grasp axis horizontal and perpendicular to the line to the neighbour.
        let to_other = Vector3::new(other.x - c.x, other.y - c.y, 0.0).normalize();
        let axis = Vector3::new(-to_other.y, to_other.x, 0.0);
        let (p1, p2) = (centre - axis * *r, centre + axis * *r);
        let frame = AxisFrame::new(&p1, &p2, &Vector3::z()).unwrap();
        let hands = PlannerHands::new(gripper, 2.0 * r, &collision);
        let checker = OpeningsChecker::new(
            &hands,
            frame,
            &obstacles,
            Some(i as u32),
            Some(&table),
            &collision,
        );
        // The tilt away from the neighbour: the sign whose approach points toward it (the palm
        // then leans away from it).
        let roll = [angle_deg, -angle_deg]
            .into_iter()
            .max_by(|a, b| {
                let f = |d: f64| frame.approach(d.to_radians()).dot(&to_other);
                f(*a).total_cmp(&f(*b))
            })
            .unwrap();
        checker.fit(roll.to_radians()).is_some()
    };
    let shipped = GripperSpec::default_hand();
    assert!(free_at(&shipped, "Cappy", 32.5), "Cappy at 32.5°");
    assert!(free_at(&shipped, "Smoothie", 55.0), "Smoothie at 55°");
    // The hand body moved 47 mm towards the TCP: its front face 48 mm behind it.
    let mut shallow = shipped.clone();
    let shift = shipped.tcp_to_palm_m() - 0.048;
    for s in &mut shallow.body {
        *s = s.with_pose(graspsim::math::Iso3::translation(0.0, 0.0, shift) * s.pose());
    }
    assert!(
        !free_at(&shallow, "Cappy", 32.5),
        "a 48 mm deep hand hits Cappy's top"
    );
}

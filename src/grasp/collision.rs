//! The planner's collision model: the hand's primitives as parry shapes (from
//! [`GripperSpec::shapes`]), tested against point sets (the segmented objects, down-sampled into
//! voxels) and against the table as a parry half-space.
//!
//! A cloud point is treated as a small ball of radius [`CollisionSettings::point_margin_m`]: a
//! primitive is inflated by that margin and the point's centre is tested for containment. Points
//! of the grasped object are allowed between the pads (that is where the object goes); points of
//! any *other* object there are a collision (the hand would close on two objects).
//!
//! Frames: the hand frame is the one of [`crate::grasp::gripper`] (TCP origin, +y closing axis,
//! +z approach); poses map the hand frame into the cloud frame. Metres throughout.

use crate::grasp::gripper::{GripperSpec, HandPart, HandShape};
use crate::math::{Iso3, Point3, Vector3};
use crate::segment::plane::Plane;
use parry3d_f64::math::Vector as PVec;
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{Ball, Cuboid, Cylinder};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Settings of the collision model (used by the gripper check of stage 3 and the sweep of stage 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct CollisionSettings {
    /// Edge of the voxels the object points are averaged into before collision checks, metres
    /// (default 0.003: finer than the pads' 12 mm thickness, coarse enough to keep the sweep fast).
    pub voxel_m: f64,
    /// Radius of the ball each (voxel) point stands for, metres (default 0.001).
    pub point_margin_m: f64,
    /// How far above the table plane every hand part must stay, metres (default 0.003).
    pub table_clearance_m: f64,
    /// Edge of the lookup grid over the voxel points, metres (default 0.05).
    pub grid_cell_m: f64,
    /// Points of the grasped object inside the hand that are tolerated as sensor noise (default 3):
    /// the hull is taken from a thin slab, so a few points elsewhere on the contact faces lie a
    /// millimetre or two beyond it; a real overlap (palm on the top, pad in a bulge) hits hundreds.
    pub max_own_hits: usize,
    /// Points of other objects inside the hand (or between the pads) that are tolerated (default 0).
    pub max_foreign_hits: usize,
    /// Points of the grasped object up to this far beyond a pad's inner face do not count, metres
    /// (default 0.004): there the pad only presses on the contact face. The mirrored back side and
    /// a centre c biased a millimetre or two toward the seen side (2.5D data) would otherwise put
    /// the far pad into the seen rim of the top.
    pub contact_tolerance_m: f64,
}

impl Default for CollisionSettings {
    fn default() -> Self {
        CollisionSettings {
            voxel_m: 0.003,
            point_margin_m: 0.001,
            table_clearance_m: 0.003,
            grid_cell_m: 0.05,
            max_own_hits: 3,
            max_foreign_hits: 0,
            contact_tolerance_m: 0.004,
        }
    }
}

impl CollisionSettings {
    /// Checks that every length is finite and of the right sign; names the bad field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (field, v, min_exclusive) in [
            ("voxel_m", self.voxel_m, true),
            ("grid_cell_m", self.grid_cell_m, true),
            ("point_margin_m", self.point_margin_m, false),
            ("table_clearance_m", self.table_clearance_m, false),
            ("contact_tolerance_m", self.contact_tolerance_m, false),
        ] {
            let ok = v.is_finite() && if min_exclusive { v > 0.0 } else { v >= 0.0 };
            if !ok {
                let want = if min_exclusive {
                    "a positive"
                } else {
                    "a non-negative"
                };
                return Err((field, format!("{want} finite length in metres, found {v}")));
            }
        }
        Ok(())
    }
}

/// A parry shape used for point containment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PrimitiveShape {
    /// A box (parry cuboid, half extents in its local frame).
    Cuboid(Cuboid),
    /// A cylinder (parry cylinder: its axis is the local **y** axis).
    Cylinder(Cylinder),
    /// A sphere.
    Ball(Ball),
    /// A capsule: the points within `radius` of the segment from local y = -`half_height` to
    /// +`half_height` (parry's capsule axis, written out: parry's capsule has no equality).
    Capsule {
        /// Half length of the segment, metres.
        half_height: f64,
        /// Radius, metres.
        radius: f64,
    },
}

impl PrimitiveShape {
    fn contains_local(&self, p: PVec) -> bool {
        match self {
            PrimitiveShape::Cuboid(c) => c.contains_local_point(p),
            PrimitiveShape::Cylinder(c) => c.contains_local_point(p),
            PrimitiveShape::Ball(b) => b.contains_local_point(p),
            PrimitiveShape::Capsule { half_height, radius } => {
                let y = p.y - p.y.clamp(-half_height, *half_height);
                p.x * p.x + y * y + p.z * p.z <= radius * radius
            }
        }
    }

    #[cfg(test)]
    fn as_shape(&self) -> Box<dyn parry3d_f64::shape::Shape> {
        match self {
            PrimitiveShape::Cuboid(c) => Box::new(*c),
            PrimitiveShape::Cylinder(c) => Box::new(*c),
            PrimitiveShape::Ball(b) => Box::new(*b),
            PrimitiveShape::Capsule { half_height, radius } => {
                Box::new(parry3d_f64::shape::Capsule::new_y(*half_height, *radius))
            }
        }
    }

    /// Half extents of the shape's local AABB.
    fn local_half_extents(&self) -> Vector3 {
        match self {
            PrimitiveShape::Cuboid(c) => Vector3::new(c.half_extents.x, c.half_extents.y, c.half_extents.z),
            PrimitiveShape::Cylinder(c) => Vector3::new(c.radius, c.half_height, c.radius),
            PrimitiveShape::Ball(b) => Vector3::new(b.radius, b.radius, b.radius),
            PrimitiveShape::Capsule { half_height, radius } => {
                Vector3::new(*radius, half_height + radius, *radius)
            }
        }
    }
}

/// One primitive of the hand prepared for queries.
#[derive(Debug, Clone, PartialEq)]
pub struct HandPrimitive {
    /// The hand part, or `None` for the closing region between the pads.
    pub part: Option<HandPart>,
    /// The exact shape (used against the table).
    pub shape: PrimitiveShape,
    /// The shape inflated by the point margin (used against points).
    pub inflated: PrimitiveShape,
    /// Pose of the parry shape in the hand frame.
    pub pose: Iso3,
    inverse: Iso3,
    /// Corner of the inflated shape's AABB in the hand frame with the smallest coordinates.
    pub aabb_min: Point3,
    /// Corner of the inflated shape's AABB in the hand frame with the largest coordinates.
    pub aabb_max: Point3,
}

impl HandPrimitive {
    fn new(part: Option<HandPart>, shape: PrimitiveShape, inflated: PrimitiveShape, pose: Iso3) -> Self {
        let he = inflated.local_half_extents();
        let rot = pose.rotation.to_rotation_matrix();
        let abs = rot.matrix().abs();
        let half = abs * he;
        let c = Point3::from(pose.translation.vector);
        HandPrimitive {
            part,
            shape,
            inflated,
            pose,
            inverse: pose.inverse(),
            aabb_min: c - half,
            aabb_max: c + half,
        }
    }

    /// True when the point (hand frame) lies in the inflated shape.
    pub fn contains(&self, p_hand: &Point3) -> bool {
        if !in_box(p_hand, &self.aabb_min, &self.aabb_max) {
            return false;
        }
        let l = self.inverse * p_hand;
        self.inflated.contains_local(PVec::new(l.x, l.y, l.z))
    }
}

fn in_box(p: &Point3, lo: &Point3, hi: &Point3) -> bool {
    p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y && p.z >= lo.z && p.z <= hi.z
}

/// The hand at one opening, as parry shapes in the hand frame.
#[derive(Debug, Clone, PartialEq)]
pub struct HandModel {
    /// Gap between the pads' inner faces, metres (clamped to the gripper's maximum).
    pub opening_m: f64,
    /// The solid parts: thumb pad, index pad, palm, wrist.
    pub solids: Vec<HandPrimitive>,
    /// The box between the pads (pad width × opening × pad length).
    pub closing: HandPrimitive,
    /// Hand-frame AABB of everything above (inflated), smallest corner.
    pub aabb_min: Point3,
    /// Hand-frame AABB of everything above (inflated), largest corner.
    pub aabb_max: Point3,
    /// Largest distance of the AABB's corners from the TCP, metres.
    pub reach_m: f64,
    /// Points of the grasped object at most this far beyond a pad's inner face (|y| ≤
    /// opening / 2 + this) do not collide with that pad, metres (0 unless set).
    pub contact_tolerance_m: f64,
}

impl HandModel {
    /// Builds the hand of `gripper` with the pads `opening` metres apart (clamped to
    /// `0..=max_opening_m`), every primitive inflated by `margin` metres for point tests.
    pub fn new(gripper: &GripperSpec, opening: f64, margin: f64) -> Self {
        let opening = if opening.is_finite() {
            opening.clamp(0.0, gripper.max_opening_m)
        } else {
            0.0
        };
        let margin = if margin.is_finite() { margin.max(0.0) } else { 0.0 };
        // parry's cylinder and capsule axes are their local y; the gripper's run along local z.
        let y_to_z = Iso3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
        let m = margin;
        let solids: Vec<HandPrimitive> = gripper
            .shapes(opening)
            .into_iter()
            .map(|s| match s {
                HandShape::Box { part, pose, half } => HandPrimitive::new(
                    Some(part),
                    PrimitiveShape::Cuboid(Cuboid::new(PVec::new(half.x, half.y, half.z))),
                    PrimitiveShape::Cuboid(Cuboid::new(PVec::new(half.x + m, half.y + m, half.z + m))),
                    pose,
                ),
                HandShape::Cylinder {
                    part,
                    pose,
                    radius,
                    half_length,
                } => HandPrimitive::new(
                    Some(part),
                    PrimitiveShape::Cylinder(Cylinder::new(half_length, radius)),
                    PrimitiveShape::Cylinder(Cylinder::new(half_length + m, radius + m)),
                    pose * y_to_z,
                ),
                HandShape::Sphere { part, pose, radius } => HandPrimitive::new(
                    Some(part),
                    PrimitiveShape::Ball(Ball::new(radius)),
                    PrimitiveShape::Ball(Ball::new(radius + m)),
                    pose,
                ),
                HandShape::Capsule {
                    part,
                    pose,
                    radius,
                    half_length,
                } => HandPrimitive::new(
                    Some(part),
                    PrimitiveShape::Capsule {
                        half_height: half_length,
                        radius,
                    },
                    PrimitiveShape::Capsule {
                        half_height: half_length,
                        radius: radius + m,
                    },
                    pose * y_to_z,
                ),
            })
            .collect();
        // The region the object occupies between the pads: as wide and long as the pads.
        let (closing_centre, closing_half) = gripper.closing_box(opening);
        let closing_cuboid = Cuboid::new(PVec::new(closing_half.x, closing_half.y, closing_half.z));
        let closing = HandPrimitive::new(
            None,
            PrimitiveShape::Cuboid(closing_cuboid),
            PrimitiveShape::Cuboid(closing_cuboid),
            Iso3::translation(closing_centre.x, closing_centre.y, closing_centre.z),
        );
        let mut lo = closing.aabb_min;
        let mut hi = closing.aabb_max;
        for s in &solids {
            lo = lo.inf(&s.aabb_min);
            hi = hi.sup(&s.aabb_max);
        }
        let reach_m = (0..8)
            .map(|k| {
                let c = Vector3::new(
                    if k & 1 == 0 { lo.x } else { hi.x },
                    if k & 2 == 0 { lo.y } else { hi.y },
                    if k & 4 == 0 { lo.z } else { hi.z },
                );
                c.norm()
            })
            .fold(0.0, f64::max);
        HandModel {
            opening_m: opening,
            solids,
            closing,
            aabb_min: lo,
            aabb_max: hi,
            reach_m,
            contact_tolerance_m: 0.0,
        }
    }

    /// The hand the planner checks with, in both the gripper check of stage 3 and the sweep of
    /// stage 4 (one collision model for both): point margin and contact tolerance from `settings`.
    pub(crate) fn for_checks(gripper: &GripperSpec, opening: f64, settings: &CollisionSettings) -> Self {
        let mut hand = Self::new(gripper, opening, settings.point_margin_m);
        hand.contact_tolerance_m = if settings.contact_tolerance_m.is_finite() {
            settings.contact_tolerance_m.max(0.0)
        } else {
            0.0
        };
        hand
    }

    /// True when a point given in the hand frame collides with the hand: inside a solid part
    /// (except a point of the grasped object within the contact tolerance of a pad's inner face),
    /// or, when `foreign` (not of the grasped object), inside the closing region.
    #[inline]
    pub(crate) fn point_collides(&self, p_hand: &Point3, foreign: bool) -> bool {
        if !in_box(p_hand, &self.aabb_min, &self.aabb_max) {
            return false;
        }
        let pressed = |s: &HandPrimitive| {
            !foreign
                && matches!(s.part, Some(HandPart::Thumb) | Some(HandPart::Index))
                && p_hand.y.abs() <= self.opening_m / 2.0 + self.contact_tolerance_m
        };
        self.solids.iter().any(|s| s.contains(p_hand) && !pressed(s))
            || (foreign && self.closing.contains(p_hand))
    }

    /// The parts of the hand as bands about its y axis (the grasp axis), for
    /// [`RollBands::may_collide`]: a point at hand-frame `y` whose distance from that axis lies in
    /// no band of a part it can hit is in no part of the hand at any roll about the axis
    /// ([`Self::point_collides`] is then false for every roll), so it can be left out of a roll
    /// sweep. Exact: each part's inflated box, turned about the axis, sweeps the band of radii
    /// between its nearest and farthest xz-corner; the pads never hold the grasped object's points
    /// within the contact tolerance, as in [`Self::point_collides`].
    pub(crate) fn roll_bands(&self) -> RollBands {
        let band = |s: &HandPrimitive, kind: BandKind| {
            let dx = s.aabb_min.x.max(-s.aabb_max.x).max(0.0);
            let dz = s.aabb_min.z.max(-s.aabb_max.z).max(0.0);
            let fx = s.aabb_min.x.abs().max(s.aabb_max.x.abs());
            let fz = s.aabb_min.z.abs().max(s.aabb_max.z.abs());
            RollBand {
                y: [s.aabb_min.y, s.aabb_max.y],
                rho2: [dx * dx + dz * dz, fx * fx + fz * fz],
                kind,
            }
        };
        let mut bands: Vec<RollBand> = self
            .solids
            .iter()
            .map(|s| {
                let pad = matches!(s.part, Some(HandPart::Thumb) | Some(HandPart::Index));
                band(s, if pad { BandKind::Pad } else { BandKind::Body })
            })
            .collect();
        bands.push(band(&self.closing, BandKind::Closing));
        RollBands {
            bands,
            pressed_half_width: self.opening_m / 2.0 + self.contact_tolerance_m,
        }
    }

    /// True when the hand at `tcp` (hand frame → cloud frame) reaches below `table` raised by
    /// `clearance` metres, i.e. intersects (or touches) the solid half-space under the table.
    /// `table.normal` points up, away from the solid.
    pub(crate) fn hits_table(&self, tcp: &Iso3, table: &Plane, clearance: f64) -> bool {
        let n = table.normal;
        let n_hand = tcp.rotation.inverse_transform_vector(&n);
        n.dot(&tcp.translation.vector) + self.lowest_along(&n_hand) <= table.offset + clearance
    }

    /// The smallest value of `n · p` over the points p of the exact solid parts (hand frame,
    /// metres; `n` a unit vector in the hand frame): how far the hand reaches along −n from the TCP.
    ///
    /// Written out (the support function of each box and cylinder) rather than asked of parry's
    /// half-space test, because the sweeps ask it for every roll of every check and parry's query
    /// builds poses and dispatches on shapes each time; a test checks it against parry.
    pub(crate) fn lowest_along(&self, n: &Vector3) -> f64 {
        self.solids
            .iter()
            .map(|s| {
                let local = s.pose.rotation.inverse_transform_vector(n);
                let centre = n.dot(&s.pose.translation.vector);
                let support = match &s.shape {
                    PrimitiveShape::Cuboid(c) => {
                        let h = c.half_extents;
                        h.x * local.x.abs() + h.y * local.y.abs() + h.z * local.z.abs()
                    }
                    PrimitiveShape::Cylinder(c) => {
                        let along = local.y.abs().min(1.0);
                        c.half_height * along + c.radius * (1.0 - along * along).max(0.0).sqrt()
                    }
                    PrimitiveShape::Ball(b) => b.radius * local.norm(),
                    PrimitiveShape::Capsule { half_height, radius } => {
                        half_height * local.y.abs() + radius * local.norm()
                    }
                };
                centre - support
            })
            .fold(f64::INFINITY, f64::min)
    }
}

/// The openings at which the planner checks a grasp `width` metres wide, widest first: the hand
/// fully open (`max_opening_m`, the paper's rigid open hand model) and, when narrower, the
/// narrowest approach (`width + approach_clearance_m`). A roll is collision-free when the hand
/// fits at one of them; both planner stages use this rule. Empty when `width` exceeds the
/// maximum opening or is not finite.
pub(crate) fn approach_openings(gripper: &GripperSpec, width: f64) -> Vec<f64> {
    if !(width.is_finite() && width <= gripper.max_opening_m) {
        return Vec::new();
    }
    let max = gripper.max_opening_m;
    let narrowest = (width.max(0.0) + gripper.approach_clearance_m).min(max);
    if narrowest < max - 1e-9 {
        vec![max, narrowest]
    } else {
        vec![max]
    }
}

/// What a band of [`RollBands`] stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BandKind {
    /// Palm or wrist: every point counts.
    Body,
    /// A pad: the grasped object's points within the contact tolerance of its face do not count.
    Pad,
    /// The region between the pads: only foreign points count.
    Closing,
}

/// One hand part turned about the hand's y axis: the y range of its box (metres) and the band of
/// squared distances from the axis (m²) its box sweeps.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RollBand {
    y: [f64; 2],
    rho2: [f64; 2],
    kind: BandKind,
}

/// The hand as bands about its y axis (see [`HandModel::roll_bands`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RollBands {
    bands: Vec<RollBand>,
    pressed_half_width: f64,
}

impl RollBands {
    /// False when a point at hand-frame `y` (metres) and squared distance `rho2` (m²) from the
    /// hand's y axis collides with the hand at no roll (see
    /// [`HandModel::roll_bands`]); `foreign` as in [`HandModel::point_collides`].
    #[inline]
    pub(crate) fn may_collide(&self, y: f64, rho2: f64, foreign: bool) -> bool {
        let pressed = !foreign && y.abs() <= self.pressed_half_width;
        self.bands.iter().any(|b| {
            let counts = match b.kind {
                BandKind::Body => true,
                BandKind::Pad => !pressed,
                BandKind::Closing => foreign,
            };
            counts && y >= b.y[0] && y <= b.y[1] && rho2 >= b.rho2[0] && rho2 <= b.rho2[1]
        })
    }
}

/// Object points averaged into voxels, each with the label of its object, and a uniform grid
/// over them for neighbourhood queries.
///
/// Written by hand rather than with kiddo: the voxel hash that down-samples the points is also
/// the lookup structure, and the sweep needs all points in a box or ball (a kd-tree's k-nearest
/// queries are not what is asked).
#[derive(Debug, Clone, Default)]
pub struct ObstacleSet {
    points: Vec<Point3>,
    labels: Vec<u32>,
    cell_m: f64,
    /// Occupied grid cells → their run of `points`. Hashed with foldhash (a fixed seed) rather
    /// than the standard SipHash: the sweep looks cells up for every hand pose it checks.
    cells: HashMap<[i32; 3], (u32, u32), foldhash::fast::FixedState>,
}

fn cell_of(p: &Point3, cell: f64) -> [i32; 3] {
    [
        floor_i32(p.x / cell),
        floor_i32(p.y / cell),
        floor_i32(p.z / cell),
    ]
}

/// `t.floor() as i32` (saturating; NaN gives 0), written out because `f64::floor` is a library
/// call on baseline x86-64 (no SSE4.1).
#[inline]
fn floor_i32(t: f64) -> i32 {
    // `as` saturates, so far-away or huge coordinates cannot overflow.
    let i = t as i64;
    let f = i.saturating_sub((t < i as f64) as i64);
    f.clamp(i32::MIN as i64, i32::MAX as i64) as i32
}

/// Averages `points` into voxels of edge `voxel_m` (non-finite points are skipped). Voxels come
/// out in a deterministic order (sorted by voxel index).
pub(crate) fn voxel_downsample(points: &[Point3], voxel_m: f64) -> Vec<Point3> {
    // Sorted (voxel, index) pairs instead of a hash map: each voxel's points are summed in input
    // order all the same, without hashing every point.
    let mut keyed: Vec<([i32; 3], u32)> = points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.coords.iter().all(|v| v.is_finite()))
        .map(|(i, p)| (cell_of(p, voxel_m), i as u32))
        .collect();
    match cell_order(&keyed, |k| k.0) {
        Some(order) => keyed = order.into_iter().map(|j| keyed[j as usize]).collect(),
        None => keyed.sort_unstable(),
    }
    keyed
        .chunk_by(|a, b| a.0 == b.0)
        .map(|group| {
            let sum = group
                .iter()
                .fold(Vector3::zeros(), |acc, &(_, i)| acc + points[i as usize].coords);
            Point3::from(sum / group.len() as f64)
        })
        .collect()
}

/// The positions of `items` in the order of their cells (lexicographic in x, then y, then z), ties
/// in position order: the order of a stable sort by `cell_of_item`. Computed as a radix sort of
/// the cells, relative to the smallest, packed with the position into one `u64` (a few passes
/// over the items instead of comparisons of three coordinates). `None` when the cells' extent and
/// the positions need more than 64 bits.
fn cell_order<T>(items: &[T], cell_of_item: impl Fn(&T) -> [i32; 3]) -> Option<Vec<u32>> {
    let n = u32::try_from(items.len()).ok()?;
    if n == 0 {
        return Some(Vec::new());
    }
    let (mut lo, mut hi) = ([i32::MAX; 3], [i32::MIN; 3]);
    for c in items.iter().map(&cell_of_item) {
        for a in 0..3 {
            lo[a] = lo[a].min(c[a]);
            hi[a] = hi[a].max(c[a]);
        }
    }
    // Bits of each axis's span and of the positions (at least one, so the shifts stay in range).
    let bits = |span: u64| (64 - span.leading_zeros()).max(1);
    let axis_bits: [u32; 3] = std::array::from_fn(|a| bits(hi[a].abs_diff(lo[a]) as u64));
    let index_bits = bits(n as u64);
    let key_bits: u32 = axis_bits.iter().sum();
    if key_bits + index_bits > 64 {
        return None;
    }
    let (shift_y, shift_x) = (axis_bits[2], axis_bits[2] + axis_bits[1]);
    let mut packed: Vec<u64> = items
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let c = cell_of_item(t);
            let rel = |a: usize| c[a].abs_diff(lo[a]) as u64;
            let key = rel(0) << shift_x | rel(1) << shift_y | rel(2);
            key << index_bits | i as u64
        })
        .collect();
    // Built in position order and sorted stably by the key bits alone: ties stay in that order.
    crate::cloud::grid::radix_sort(&mut packed, index_bits, key_bits);
    let mask = (1u64 << index_bits) - 1;
    Some(packed.into_iter().map(|v| (v & mask) as u32).collect())
}

impl ObstacleSet {
    /// Builds the set from labelled objects (label, points): each object is down-sampled into
    /// voxels of `settings.voxel_m`, then all voxels are put in a grid of `settings.grid_cell_m`.
    pub fn new<'a>(
        objects: impl IntoIterator<Item = (u32, &'a [Point3])>,
        settings: &CollisionSettings,
    ) -> Self {
        let voxel = if settings.voxel_m.is_finite() && settings.voxel_m > 0.0 {
            settings.voxel_m
        } else {
            0.003
        };
        let cell_m = if settings.grid_cell_m.is_finite() && settings.grid_cell_m > 0.0 {
            settings.grid_cell_m
        } else {
            0.05
        };
        // Objects down-sampled in parallel, concatenated in the order given.
        let objects: Vec<(u32, &[Point3])> = objects.into_iter().collect();
        let mut tagged: Vec<([i32; 3], Point3, u32)> = objects
            .par_iter()
            .flat_map_iter(|&(label, pts)| {
                voxel_downsample(pts, voxel)
                    .into_iter()
                    .map(move |p| (cell_of(&p, cell_m), p, label))
            })
            .collect();
        match cell_order(&tagged, |t| t.0) {
            Some(order) => tagged = order.into_iter().map(|j| tagged[j as usize]).collect(),
            None => tagged.sort_by_key(|t| t.0),
        }
        let mut cells = HashMap::default();
        let mut start = 0usize;
        for i in 1..=tagged.len() {
            if i == tagged.len() || tagged[i].0 != tagged[start].0 {
                cells.insert(tagged[start].0, (start as u32, i as u32));
                start = i;
            }
        }
        let points = tagged.iter().map(|t| t.1).collect();
        let labels = tagged.iter().map(|t| t.2).collect();
        ObstacleSet {
            points,
            labels,
            cell_m,
            cells,
        }
    }

    /// Number of voxel points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True when there is no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The voxel points (cloud frame, metres).
    pub fn points(&self) -> &[Point3] {
        &self.points
    }

    /// The object label of each voxel point.
    pub fn labels(&self) -> &[u32] {
        &self.labels
    }

    /// Calls `f(index)` for every point within `radius` metres of `centre`.
    pub(crate) fn for_each_within(&self, centre: &Point3, radius: f64, mut f: impl FnMut(usize)) {
        if self.points.is_empty()
            || radius.is_nan()
            || radius < 0.0
            || !centre.coords.iter().all(|v| v.is_finite())
        {
            return;
        }
        let r = Vector3::repeat(radius);
        let (lo, hi) = (
            cell_of(&(centre - r), self.cell_m),
            cell_of(&(centre + r), self.cell_m),
        );
        let n_cells = (0..3)
            .map(|k| (hi[k] as i64 - lo[k] as i64 + 1) as u128)
            .product::<u128>();
        let r2 = radius * radius;
        let mut visit = |range: (u32, u32)| {
            for i in range.0 as usize..range.1 as usize {
                if (self.points[i] - centre).norm_squared() <= r2 {
                    f(i);
                }
            }
        };
        if n_cells > self.cells.len() as u128 {
            // A huge ball: walking the occupied cells is cheaper than the empty ones.
            let mut ranges: Vec<(u32, u32)> = self
                .cells
                .iter()
                .filter(|(k, _)| (0..3).all(|d| k[d] >= lo[d] && k[d] <= hi[d]))
                .map(|(_, v)| *v)
                .collect();
            ranges.sort_unstable();
            ranges.into_iter().for_each(&mut visit);
            return;
        }
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    if let Some(&range) = self.cells.get(&[x, y, z]) {
                        visit(range);
                    }
                }
            }
        }
    }
}

/// Counts points in the hand and decides whether they amount to a collision.
#[derive(Debug, Clone, Copy)]
pub(crate) struct HitCounter {
    own: usize,
    foreign: usize,
    max_own: usize,
    max_foreign: usize,
}

impl HitCounter {
    /// A counter with the tolerances of `settings`.
    pub(crate) fn new(settings: &CollisionSettings) -> Self {
        HitCounter {
            own: 0,
            foreign: 0,
            max_own: settings.max_own_hits,
            max_foreign: settings.max_foreign_hits,
        }
    }

    /// Records one point in the hand; returns true once the hits amount to a collision.
    #[inline]
    pub(crate) fn hit(&mut self, foreign: bool) -> bool {
        if foreign {
            self.foreign += 1;
        } else {
            self.own += 1;
        }
        self.collided()
    }

    /// True when more points than tolerated are in the hand.
    pub(crate) fn collided(&self) -> bool {
        self.own > self.max_own || self.foreign > self.max_foreign
    }
}

/// True when the hand at `tcp` (hand frame → cloud frame) collides with the table (if any) or
/// with the obstacle points (beyond the tolerated hits); points labelled `own` (the grasped
/// object) are allowed between the pads.
/// This is the general single-pose check; the rotation sweep uses the faster
/// [`crate::grasp::pose::RollChecker`].
pub(crate) fn hand_collides(
    hand: &HandModel,
    tcp: &Iso3,
    obstacles: &ObstacleSet,
    own: Option<u32>,
    table: Option<&Plane>,
    settings: &CollisionSettings,
) -> bool {
    if let Some(t) = table
        && hand.hits_table(tcp, t, settings.table_clearance_m)
    {
        return true;
    }
    let inv = tcp.inverse();
    let mut hits = HitCounter::new(settings);
    obstacles.for_each_within(&Point3::from(tcp.translation.vector), hand.reach_m, |i| {
        if !hits.collided() {
            let local = inv * obstacles.points[i];
            let foreign = Some(obstacles.labels[i]) != own;
            if hand.point_collides(&local, foreign) {
                hits.hit(foreign);
            }
        }
    });
    hits.collided()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table() -> Plane {
        Plane {
            normal: Vector3::z(),
            offset: 0.0,
        }
    }

    #[test]
    fn pads_palm_and_closing_region() {
        let g = GripperSpec::default_hand();
        let hand = HandModel::new(&g, 0.06, 0.0);
        // Pad centre of the index finger.
        let pad_z = g.closing_box(0.06).0.z;
        let pad = Point3::new(0.0, 0.03 + g.finger_thickness_m() / 2.0, pad_z);
        assert!(hand.point_collides(&pad, false));
        // Between the pads: only foreign points collide.
        let mid = Point3::new(0.0, 0.0, pad_z);
        assert!(!hand.point_collides(&mid, false));
        assert!(hand.point_collides(&mid, true));
        // Palm and wrist.
        // (The calliper's palm centre 130 mm and wrist centre 205 mm behind the TCP, wrist radius
        // 35 mm: models/grippers/ottobock_calliper.urdf.)
        assert!(hand.point_collides(&Point3::new(0.0, 0.0, -0.13), false));
        assert!(hand.point_collides(&Point3::new(0.0, 0.0, -0.205), false));
        // Beyond the wrist radius but within the palm's x extent → free at wrist height.
        let beside_wrist = Point3::new(0.0, 0.035 + 0.005, -0.205);
        assert!(!hand.point_collides(&beside_wrist, false));
        // Far away.
        assert!(!hand.point_collides(&Point3::new(0.5, 0.0, 0.0), true));
        assert!(hand.reach_m > (0.012 + g.mount.translation.z) * 0.9);
    }

    #[test]
    fn own_points_may_press_on_the_pads() {
        let g = GripperSpec::default_hand();
        let settings = CollisionSettings {
            contact_tolerance_m: 0.004,
            ..Default::default()
        };
        let hand = HandModel::for_checks(&g, 0.06, &settings);
        let z = g.closing_box(0.06).0.z;
        // 3 mm into the index pad: the grasped object's point is forgiven, a neighbour's is not.
        assert!(!hand.point_collides(&Point3::new(0.0, 0.033, z), false));
        assert!(hand.point_collides(&Point3::new(0.0, 0.033, z), true));
        // 6 mm in is a collision for any point.
        assert!(hand.point_collides(&Point3::new(0.0, 0.036, z), false));
        assert!(!HandModel::new(&g, 0.06, 0.0).point_collides(&Point3::new(0.0, 0.029, z), false));
    }

    #[test]
    fn table_half_space() {
        let g = GripperSpec::default_hand();
        let hand = HandModel::new(&g, 0.06, 0.0);
        // Approach from above (hand +z = world -z): tips reach tip_beyond_tcp below the TCP.
        let down = Iso3::from_parts(
            nalgebra::Translation3::new(
                0.0,
                0.0,
                {
                    let (c, h) = g.closing_box(0.0);
                    c.z + h.z
                } + 0.01,
            ),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
        );
        assert!(!hand.hits_table(&down, &table(), 0.0));
        assert!(
            hand.hits_table(&down, &table(), 0.02),
            "clearance lifts the forbidden space"
        );
        let low = Iso3::from_parts(nalgebra::Translation3::new(0.0, 0.0, 0.005), down.rotation);
        assert!(hand.hits_table(&low, &table(), 0.0));
        // Horizontal approach: the palm's x half extent (0.04) hangs below a TCP at 3 cm.
        let side = Iso3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 0.03),
            nalgebra::UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f64::consts::FRAC_PI_2),
        );
        assert!(hand.hits_table(&side, &table(), 0.0));
    }

    /// parry's half-space test, the reference for [`HandModel::hits_table`].
    fn hits_table_parry(hand: &HandModel, tcp: &Iso3, table: &Plane, clearance: f64) -> bool {
        use parry3d_f64::math::Pose as PPose;
        use parry3d_f64::shape::HalfSpace;
        let n = table.normal;
        let origin = n * (table.offset + clearance);
        let half_space = HalfSpace::new(PVec::new(n.x, n.y, n.z));
        let table_pose = PPose::translation(origin.x, origin.y, origin.z);
        hand.solids.iter().any(|s| {
            let pose: PPose = (tcp * s.pose).into();
            parry3d_f64::query::intersection_test(&table_pose, &half_space, &pose, &*s.shape.as_shape())
                .map(|r| r.intersecting)
                .unwrap_or(true)
        })
    }

    #[test]
    fn points_ruled_out_for_every_roll_never_collide() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(23);
        let g = GripperSpec::default_hand();
        let mut hand = HandModel::new(&g, 0.05, 0.002);
        hand.contact_tolerance_m = 0.002;
        let (mut ruled_out, mut hits) = (0, 0);
        for _ in 0..20_000 {
            let p = Point3::new(
                rng.random_range(-0.12..0.12),
                rng.random_range(-0.08..0.08),
                rng.random_range(-0.30..0.05),
            );
            let foreign = rng.random_bool(0.3);
            let rho = (p.x * p.x + p.z * p.z).sqrt();
            let phi = p.z.atan2(p.x);
            let may = hand.roll_bands().may_collide(p.y, rho * rho, foreign);
            for k in 0..72 {
                let a = phi + k as f64 * std::f64::consts::PI / 36.0;
                let q = Point3::new(rho * a.cos(), p.y, rho * a.sin());
                if hand.point_collides(&q, foreign) {
                    hits += 1;
                    assert!(may, "{q:?} (foreign {foreign}) collides but was ruled out");
                }
            }
            ruled_out += !may as usize;
        }
        assert!(
            ruled_out > 1000 && hits > 1000,
            "both cases exercised: {ruled_out} {hits}"
        );
    }

    #[test]
    fn table_test_agrees_with_parry() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let g = GripperSpec::default_hand();
        let mut both = [0usize; 2];
        for _ in 0..4000 {
            let hand = HandModel::new(&g, rng.random_range(0.0..0.1), 0.0);
            let axis = Vector3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            );
            let rot = nalgebra::UnitQuaternion::from_scaled_axis(axis * 3.0);
            let tcp = Iso3::from_parts(
                nalgebra::Translation3::new(0.0, 0.0, rng.random_range(-0.05..0.25)),
                rot,
            );
            let tilt = Vector3::new(rng.random_range(-0.2..0.2), rng.random_range(-0.2..0.2), 1.0);
            let plane = Plane::new(tilt.normalize(), rng.random_range(-0.02..0.02)).unwrap();
            let clearance = rng.random_range(0.0..0.01);
            let (ours, parry) = (
                hand.hits_table(&tcp, &plane, clearance),
                hits_table_parry(&hand, &tcp, &plane, clearance),
            );
            if ours != parry {
                // Only a pose within rounding of touching may disagree.
                let n_hand = tcp.rotation.inverse_transform_vector(&plane.normal);
                let gap = plane.normal.dot(&tcp.translation.vector) + hand.lowest_along(&n_hand)
                    - plane.offset
                    - clearance;
                assert!(gap.abs() < 1e-9, "disagree at gap {gap}");
            }
            both[ours as usize] += 1;
        }
        assert!(both[0] > 500 && both[1] > 500, "both answers exercised: {both:?}");
    }

    #[test]
    fn voxel_means_match_a_hash_map_of_floored_cells() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(31);
        // Negative and positive coordinates, points on cell faces, non-finite points.
        let mut pts: Vec<Point3> = (0..5000)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.2..0.2),
                    rng.random_range(-0.05..0.3),
                    rng.random_range(-0.1..0.1),
                )
            })
            .collect();
        pts.extend([Point3::new(0.0, -0.003, 0.006), Point3::new(-0.009, 0.0, 0.0)]);
        pts.push(Point3::new(f64::NAN, 0.0, 0.0));
        pts.push(Point3::new(0.0, f64::INFINITY, 0.0));
        let voxel = 0.003;
        let mut reference: std::collections::BTreeMap<[i64; 3], (Vector3, u32)> = Default::default();
        for p in pts.iter().filter(|p| p.coords.iter().all(|v| v.is_finite())) {
            let key = [0, 1, 2].map(|a| (p[a] / voxel).floor() as i64);
            let e = reference.entry(key).or_insert((Vector3::zeros(), 0));
            e.0 += p.coords;
            e.1 += 1;
        }
        let expected: Vec<Point3> = reference
            .values()
            .map(|(s, n)| Point3::from(s / *n as f64))
            .collect();
        assert_eq!(voxel_downsample(&pts, voxel), expected);
        assert_eq!(floor_i32(-0.5), -1);
        assert_eq!(floor_i32(2.0), 2);
        assert_eq!(floor_i32(f64::NAN), 0);
        assert_eq!(floor_i32(1e300), i32::MAX);
        assert_eq!(floor_i32(f64::NEG_INFINITY), i32::MIN);
    }

    #[test]
    fn cell_order_is_a_stable_sort_by_cell() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        for spread in [1, 3, 40, 50_000] {
            // Many ties (small spreads) and negative cells; the payload tells ties apart.
            let items: Vec<([i32; 3], usize)> = (0..2000)
                .map(|i| ([0, 1, 2].map(|_| rng.random_range(-spread..=spread)), i))
                .collect();
            let mut expected = items.clone();
            expected.sort_by_key(|t| t.0);
            let order = cell_order(&items, |t| t.0).expect("fits 64 bits");
            let got: Vec<([i32; 3], usize)> = order.iter().map(|&j| items[j as usize]).collect();
            assert_eq!(got, expected, "spread {spread}");
        }
        assert_eq!(
            cell_order(&Vec::<([i32; 3], ())>::new(), |t| t.0),
            Some(Vec::new())
        );
        assert_eq!(cell_order(&[([5, -7, 9], ())], |t| t.0), Some(vec![0]));
        // The whole i32 range on every axis does not fit one u64: the caller sorts instead.
        let wide = [([i32::MIN; 3], ()), ([i32::MAX; 3], ())];
        assert_eq!(cell_order(&wide, |t| t.0), None);
    }

    #[test]
    fn voxels_and_ball_queries() {
        let pts: Vec<Point3> = (0..1000)
            .map(|i| Point3::new(i as f64 * 0.001, 0.0, 0.0))
            .collect();
        let vox = voxel_downsample(&pts, 0.01);
        assert_eq!(vox.len(), 100);
        let set = ObstacleSet::new([(0u32, pts.as_slice())], &CollisionSettings::default());
        let mut n = 0;
        set.for_each_within(&Point3::new(0.5, 0.0, 0.0), 0.1, |_| n += 1);
        let brute = set
            .points()
            .iter()
            .filter(|p| (*p - Point3::new(0.5, 0.0, 0.0)).norm() <= 0.1)
            .count();
        assert_eq!(n, brute);
        let mut all = 0;
        set.for_each_within(&Point3::origin(), 1e9, |_| all += 1);
        assert_eq!(all, set.len());
        set.for_each_within(&Point3::new(f64::NAN, 0.0, 0.0), 1.0, |_| {
            panic!("no point for a NaN centre")
        });
    }

    #[test]
    fn hit_tolerance() {
        let s = CollisionSettings {
            max_own_hits: 2,
            max_foreign_hits: 0,
            ..Default::default()
        };
        let mut h = HitCounter::new(&s);
        assert!(!h.hit(false) && !h.hit(false));
        assert!(h.hit(false), "the third own point is one too many");
        let mut h = HitCounter::new(&s);
        assert!(h.hit(true), "no foreign point is tolerated");
    }

    #[test]
    fn bad_settings_name_the_field() {
        let s = CollisionSettings {
            voxel_m: 0.0,
            ..Default::default()
        };
        assert_eq!(s.validate().unwrap_err().0, "voxel_m");
        assert!(CollisionSettings::default().validate().is_ok());
    }
}

//! Stage 4: the grasp pose (paper Sec. 5). The hand is rotated about the grasp axis (through p1 and
//! p2) in steps over 180°; each roll is checked for collisions with the table, the grasped object
//! and every other object; the middle of the largest contiguous collision-free range is taken.
//!
//! Roll convention (see [`AxisFrame`]): the hand's closing axis +y runs from p1 to p2 and its
//! origin (the TCP) is the midpoint. At roll 0 the approach direction (hand +z) is straight down:
//! −up with its component along the axis removed. A positive roll θ turns the approach about +y
//! by the right-hand rule: `approach(θ) = cos θ · z0 + sin θ · x0`, with `x0 = y × z0`. So ±90°
//! are the two horizontal approaches, perpendicular to the axis.

use crate::grasp::collision::{CollisionSettings, HandModel, HitCounter, ObstacleSet, approach_openings};
use crate::grasp::gripper::GripperSpec;
use crate::math::{Iso3, Matrix3, Point3, UnitQuat, Vector3, any_orthogonal};
use crate::segment::plane::Plane;
use serde::{Deserialize, Serialize};

/// Settings of the rotation sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PoseSettings {
    /// First roll of the sweep, degrees (default −90).
    pub roll_min_deg: f64,
    /// Last roll of the sweep, degrees (default +90; with the default step: 37 rolls).
    pub roll_max_deg: f64,
    /// Step between rolls, degrees (default 5, as in the paper).
    pub roll_step_deg: f64,
    /// The collision model (also used by the gripper check of stage 3).
    pub collision: CollisionSettings,
    /// When several collision-free ranges are equally large (within one step), take the one whose
    /// middle approach direction (cloud frame, need not be unit) is closest to this, instead of the
    /// one nearest roll 0. A robot sets it to the direction from its base toward the workspace, so
    /// that of two mirror-image side grasps it gets the one on its own side. Default `None`.
    pub preferred_approach: Option<Vector3>,
}

impl Default for PoseSettings {
    fn default() -> Self {
        PoseSettings {
            roll_min_deg: -90.0,
            roll_max_deg: 90.0,
            roll_step_deg: 5.0,
            collision: Default::default(),
            preferred_approach: None,
        }
    }
}

impl PoseSettings {
    /// Checks the numbers; names the bad field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.roll_step_deg.is_finite() && self.roll_step_deg > 0.0) {
            return Err((
                "roll_step_deg",
                format!("a positive finite angle, found {}", self.roll_step_deg),
            ));
        }
        if !(self.roll_min_deg.is_finite()
            && self.roll_max_deg.is_finite()
            && self.roll_min_deg <= self.roll_max_deg)
        {
            return Err((
                "roll_max_deg",
                format!(
                    "finite with roll_min_deg <= roll_max_deg, found {} > {}",
                    self.roll_min_deg, self.roll_max_deg
                ),
            ));
        }
        if (self.roll_max_deg - self.roll_min_deg) / self.roll_step_deg > 100_000.0 {
            return Err(("roll_step_deg", "at most 100000 rolls in the sweep".into()));
        }
        self.collision.validate()
    }

    /// The rolls of the sweep in degrees, from `roll_min_deg` to `roll_max_deg` inclusive.
    pub fn rolls_deg(&self) -> Vec<f64> {
        let n = ((self.roll_max_deg - self.roll_min_deg) / self.roll_step_deg + 1e-9).floor() as usize + 1;
        (0..n)
            .map(|k| self.roll_min_deg + k as f64 * self.roll_step_deg)
            .collect()
    }
}

/// The frame of the grasp axis at roll 0: TCP (midpoint of p1, p2), closing axis y (p1 → p2),
/// approach z0 (−up made perpendicular to y) and x0 = y × z0. Cloud frame, metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFrame {
    /// The tool centre point: midway between p1 and p2.
    pub tcp: Point3,
    /// Unit x of the hand at roll 0.
    pub x0: Vector3,
    /// Unit closing axis (hand +y), from p1 to p2.
    pub axis: Vector3,
    /// Unit approach at roll 0 (hand +z).
    pub z0: Vector3,
}

impl AxisFrame {
    /// The frame for contacts `p1`, `p2` and the up direction. `None` when p1 = p2 or a value
    /// is not finite. When the axis is parallel to up, z0 is any direction perpendicular to it.
    pub fn new(p1: &Point3, p2: &Point3, up: &Vector3) -> Option<Self> {
        let d = p2 - p1;
        let len = d.norm();
        if len <= 1e-12 || !len.is_finite() || !up.iter().all(|v| v.is_finite()) {
            return None;
        }
        let axis = d / len;
        let down = -up.try_normalize(1e-12).unwrap_or_else(Vector3::z);
        let z = down - axis * axis.dot(&down);
        let z0 = z.try_normalize(1e-6).unwrap_or_else(|| any_orthogonal(&axis));
        let x0 = axis.cross(&z0);
        Some(AxisFrame {
            tcp: Point3::from((p1.coords + p2.coords) / 2.0),
            x0,
            axis,
            z0,
        })
    }

    /// The frame with its TCP moved to `tcp`.
    pub fn at(&self, tcp: Point3) -> Self {
        AxisFrame { tcp, ..*self }
    }

    /// Approach direction (hand +z) at `roll` radians.
    pub fn approach(&self, roll: f64) -> Vector3 {
        self.z0 * roll.cos() + self.x0 * roll.sin()
    }

    /// The hand pose (hand frame → cloud frame) at `roll` radians.
    pub(crate) fn hand_pose(&self, roll: f64) -> Iso3 {
        let (s, c) = roll.sin_cos();
        let x = self.x0 * c - self.z0 * s;
        let z = self.x0 * s + self.z0 * c;
        // The columns are orthonormal by construction: convert directly (Shepperd's method)
        // instead of nalgebra's iterative `from_matrix`, which re-orthogonalises.
        let m = Matrix3::from_columns(&[x, self.axis, z]);
        let rot = UnitQuat::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
        Iso3::from_parts(nalgebra::Translation3::from(self.tcp.coords), rot)
    }
}

/// Fast collision checks of one hand at many rolls about one axis: the nearby obstacle points are
/// expressed once in the axis frame, so each roll costs one 2D rotation per point.
#[derive(Debug, Clone)]
pub(crate) struct RollChecker<'h> {
    hand: &'h HandModel,
    /// x0·q, axis·q and z0·q of each candidate point q − tcp (structure of arrays, so the box
    /// test of a roll runs four points at a time), and whether it is foreign.
    local_x: Vec<f64>,
    local_y: Vec<f64>,
    local_z: Vec<f64>,
    foreign: Vec<bool>,
    table: Option<TableInAxisFrame>,
    tolerance: HitCounter,
}

/// The table as a roll checker needs it: the normal's components along x0, the axis and z0 of the
/// axis frame, the normal's component of the TCP, and the height the hand must stay above.
#[derive(Debug, Clone, Copy)]
struct TableInAxisFrame {
    normal_axis: [f64; 3],
    tcp_height: f64,
    limit: f64,
}

impl<'h> RollChecker<'h> {
    /// Collects the points of `obstacles` that the hand can reach about `frame` (labels other than
    /// `own` are foreign: forbidden between the pads too) and remembers the table.
    pub(crate) fn new(
        hand: &'h HandModel,
        frame: AxisFrame,
        obstacles: &ObstacleSet,
        own: Option<u32>,
        table: Option<&Plane>,
        settings: &CollisionSettings,
    ) -> Self {
        Self::new_filtered(hand, frame, obstacles, own, table, settings, |_| true)
    }

    /// As [`RollChecker::new`], keeping only the points whose label passes `keep`.
    pub(crate) fn new_filtered(
        hand: &'h HandModel,
        frame: AxisFrame,
        obstacles: &ObstacleSet,
        own: Option<u32>,
        table: Option<&Plane>,
        settings: &CollisionSettings,
        keep: impl Fn(u32) -> bool,
    ) -> Self {
        let (pts, labels) = (obstacles.points(), obstacles.labels());
        let mut near = Vec::new();
        obstacles.for_each_within(&frame.tcp, hand.reach_m, |i| {
            if keep(labels[i]) {
                near.push((pts[i], Some(labels[i]) != own));
            }
        });
        Self::from_points(hand, frame, near, table, settings)
    }

    /// A checker over explicit points (cloud frame), each flagged foreign (not of the grasped
    /// object) or not.
    pub(crate) fn from_points(
        hand: &'h HandModel,
        frame: AxisFrame,
        points: impl IntoIterator<Item = (Point3, bool)>,
        table: Option<&Plane>,
        settings: &CollisionSettings,
    ) -> Self {
        let y_lo = hand.aabb_min.y;
        let y_hi = hand.aabb_max.y;
        // No roll brings a point farther from the axis than the hand's farthest corner.
        let r_xz2 = hand.aabb_min.x.abs().max(hand.aabb_max.x.abs()).powi(2)
            + hand.aabb_min.z.abs().max(hand.aabb_max.z.abs()).powi(2);
        // Points that no roll brings into the hand are left out once, here.
        let bands = hand.roll_bands();
        const BUCKETS: usize = 16;
        let bucket_scale = BUCKETS as f64 / y_lo.abs().max(y_hi.abs()).max(1e-9);
        let mut counts = [0usize; BUCKETS];
        let points = points.into_iter();
        let mut kept: Vec<(u8, f64, f64, f64, bool)> = Vec::with_capacity(points.size_hint().0);
        for (p, foreign) in points {
            let q = p - frame.tcp;
            let ya = frame.axis.dot(&q);
            if ya < y_lo || ya > y_hi {
                continue;
            }
            let (xa, za) = (frame.x0.dot(&q), frame.z0.dot(&q));
            let rho2 = xa * xa + za * za;
            if rho2 > r_xz2 || !bands.may_collide(ya, rho2, foreign) {
                continue;
            }
            let b = ((ya.abs() * bucket_scale) as usize).min(BUCKETS - 1);
            counts[b] += 1;
            kept.push((b as u8, xa, ya, za, foreign));
        }
        // Farthest from the hand's middle along the axis first, by buckets of |y| (a counting
        // sort): a colliding roll's hits are found soonest there, beside and beyond the pads.
        // Any order gives the same answer; this one keeps colliding rolls' scans short.
        let mut start = [0usize; BUCKETS];
        let mut acc = 0;
        for b in (0..BUCKETS).rev() {
            start[b] = acc;
            acc += counts[b];
        }
        let n = kept.len();
        let (mut local_x, mut local_y, mut local_z, mut is_foreign) =
            (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![false; n]);
        for (b, xa, ya, za, foreign) in kept {
            let at = start[b as usize];
            start[b as usize] += 1;
            local_x[at] = xa;
            local_y[at] = ya;
            local_z[at] = za;
            is_foreign[at] = foreign;
        }
        RollChecker {
            hand,
            local_x,
            local_y,
            local_z,
            foreign: is_foreign,
            table: table.map(|t| TableInAxisFrame {
                normal_axis: [
                    t.normal.dot(&frame.x0),
                    t.normal.dot(&frame.axis),
                    t.normal.dot(&frame.z0),
                ],
                tcp_height: t.normal.dot(&frame.tcp.coords),
                limit: t.offset + settings.table_clearance_m,
            }),
            tolerance: HitCounter::new(settings),
        }
    }

    /// Number of candidate points kept.
    pub(crate) fn n_candidates(&self) -> usize {
        self.foreign.len()
    }

    /// True when the hand at `roll` radians collides with the table or a candidate point.
    pub(crate) fn collides(&self, roll: f64) -> bool {
        self.collides_hinted(roll, &mut Vec::new())
    }

    /// [`RollChecker::collides`] for a run of nearby rolls: `recent` holds the candidates that were
    /// in the hand at the previous roll (filled by this call; start with an empty vector) and is
    /// tested first, since neighbouring rolls mostly hit the same points. The answer is the same
    /// as without the hint: a collision is a count of points in the hand, whatever their order.
    pub(crate) fn collides_hinted(&self, roll: f64, recent: &mut Vec<u32>) -> bool {
        let (s, c) = roll.sin_cos();
        if let Some(t) = &self.table {
            // The table normal in the hand frame at this roll (as HandModel::hits_table).
            let [nx, ny, nz] = t.normal_axis;
            let n_hand = Vector3::new(nx * c - nz * s, ny, nx * s + nz * c);
            if t.tcp_height + self.hand.lowest_along(&n_hand) <= t.limit {
                return true;
            }
        }
        let (lo, hi) = (&self.hand.aabb_min, &self.hand.aabb_max);
        let (xs, ys, zs) = (&self.local_x, &self.local_y, &self.local_z);
        // Hand coordinates: x(θ) = x0 cos θ − z0 sin θ, z(θ) = x0 sin θ + z0 cos θ.
        let in_box = |i: usize| {
            let hx = xs[i] * c - zs[i] * s;
            let hz = xs[i] * s + zs[i] * c;
            (hx >= lo.x) & (hx <= hi.x) & (hz >= lo.z) & (hz <= hi.z)
        };
        let in_hand = |i: usize| {
            let hx = xs[i] * c - zs[i] * s;
            let hz = xs[i] * s + zs[i] * c;
            self.hand
                .point_collides(&Point3::new(hx, ys[i], hz), self.foreign[i])
        };
        let mut hits = self.tolerance;
        if recent
            .iter()
            .any(|&i| in_box(i as usize) && in_hand(i as usize) && hits.hit(self.foreign[i as usize]))
        {
            return true;
        }
        recent.clear();
        let mut hits = self.tolerance;
        let n = self.foreign.len();
        let mut i = 0;
        while i < n {
            // Box test of four points without branches; the exact test only for those inside.
            let lanes = (n - i).min(4);
            let mut mask = 0u32;
            for l in 0..lanes {
                mask |= (in_box(i + l) as u32) << l;
            }
            while mask != 0 {
                let j = i + mask.trailing_zeros() as usize;
                mask &= mask - 1;
                if in_hand(j) {
                    recent.push(j as u32);
                    if hits.hit(self.foreign[j]) {
                        return true;
                    }
                }
            }
            i += lanes;
        }
        false
    }
}

/// The planner's hand for one grasp at each of its approach openings (see
/// `approach_openings`), widest first. Stage 3's gripper check and stage 4's sweep both check a
/// roll with these hands: the roll is collision-free when the hand fits at one of the openings.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannerHands {
    /// The openings, metres, widest first.
    pub openings: Vec<f64>,
    /// The hand at each opening (the collision model of `HandModel::for_checks`).
    pub hands: Vec<HandModel>,
}

impl PlannerHands {
    /// The hands for a grasp `width` metres wide (none when it is wider than the hand opens).
    pub fn new(gripper: &GripperSpec, width: f64, collision: &CollisionSettings) -> Self {
        let openings = approach_openings(gripper, width);
        let hands = openings
            .iter()
            .map(|&o| HandModel::for_checks(gripper, o, collision))
            .collect();
        PlannerHands { openings, hands }
    }
}

/// `RollChecker`s of the same points for every hand of a [`PlannerHands`].
#[derive(Debug, Clone)]
pub struct OpeningsChecker<'h> {
    checkers: Vec<RollChecker<'h>>,
}

impl<'h> OpeningsChecker<'h> {
    /// Checkers of `obstacles` about `frame` (labels other than `own` foreign) and `table`.
    pub fn new(
        hands: &'h PlannerHands,
        frame: AxisFrame,
        obstacles: &ObstacleSet,
        own: Option<u32>,
        table: Option<&Plane>,
        settings: &CollisionSettings,
    ) -> Self {
        OpeningsChecker {
            checkers: hands
                .hands
                .iter()
                .map(|h| RollChecker::new(h, frame, obstacles, own, table, settings))
                .collect(),
        }
    }

    /// Checkers of explicit points (cloud frame), each flagged foreign or not.
    pub fn from_points(
        hands: &'h PlannerHands,
        frame: AxisFrame,
        points: &[(Point3, bool)],
        table: Option<&Plane>,
        settings: &CollisionSettings,
    ) -> Self {
        OpeningsChecker {
            checkers: hands
                .hands
                .iter()
                .map(|h| RollChecker::from_points(h, frame, points.iter().copied(), table, settings))
                .collect(),
        }
    }

    /// The index (into the hands' openings) of the widest opening at which the hand at `roll`
    /// radians is collision-free, `None` when it collides at every one. `recent` holds one hint
    /// vector per opening (see [`RollChecker::collides_hinted`]; resized as needed).
    pub(crate) fn fit_hinted(&self, roll: f64, recent: &mut Vec<Vec<u32>>) -> Option<usize> {
        recent.resize_with(self.checkers.len(), Vec::new);
        self.checkers
            .iter()
            .zip(recent.iter_mut())
            .position(|(c, r)| !c.collides_hinted(roll, r))
    }

    /// `OpeningsChecker::fit_hinted` without hints.
    pub fn fit(&self, roll: f64) -> Option<usize> {
        self.checkers.iter().position(|c| !c.collides(roll))
    }

    /// Candidate points of the widest hand's checker.
    pub fn n_candidates(&self) -> usize {
        self.checkers.first().map_or(0, RollChecker::n_candidates)
    }
}

/// The widest opening in `lo..=hi` (metres, tried from `hi` down in steps of `step`, then `lo`)
/// at which the hand at `roll` radians about `frame` is free of `obstacles` (labels other than
/// `own` foreign) and `table`; `lo` when none is. The approach opening of a planned grasp: fully
/// open unless the neighbours leave no room.
#[allow(clippy::too_many_arguments)]
pub(crate) fn widest_free_opening(
    gripper: &GripperSpec,
    collision: &CollisionSettings,
    frame: &AxisFrame,
    roll: f64,
    obstacles: &ObstacleSet,
    own: Option<u32>,
    table: Option<&Plane>,
    (lo, hi, step): (f64, f64, f64),
) -> f64 {
    let step = if step.is_finite() && step > 0.0 {
        step
    } else {
        0.001
    };
    let n = ((hi - lo) / step + 1e-9).floor().max(0.0) as usize;
    (0..=n)
        .map(|k| hi - k as f64 * step)
        .chain(std::iter::once(lo))
        .find(|&o| {
            let hand = HandModel::for_checks(gripper, o, collision);
            !RollChecker::new(&hand, *frame, obstacles, own, table, collision).collides(roll)
        })
        .unwrap_or(lo)
}

/// The largest run of `true` in `free` as inclusive indices (first, last). Ties go to the run whose
/// middle is nearest the middle of the slice (roll 0 in the default sweep), then to the first.
pub(crate) fn largest_free_range(free: &[bool]) -> Option<(usize, usize)> {
    let mid2 = free.len().saturating_sub(1) as i64; // twice the middle index
    let mut best: Option<(usize, usize)> = None;
    let mut i = 0;
    while i < free.len() {
        if !free[i] {
            i += 1;
            continue;
        }
        let start = i;
        while i + 1 < free.len() && free[i + 1] {
            i += 1;
        }
        let cand = (start, i);
        best = match best {
            None => Some(cand),
            Some(b) => {
                let (lb, lc) = (b.1 - b.0, cand.1 - cand.0);
                let off = |r: (usize, usize)| ((r.0 + r.1) as i64 - mid2).abs();
                if lc > lb || (lc == lb && off(cand) < off(b)) {
                    Some(cand)
                } else {
                    Some(b)
                }
            }
        };
        i += 1;
    }
    best
}

/// Like [`largest_free_range`], but among the runs within one step of the largest length the one
/// whose middle roll's approach direction has the largest component along `preferred` wins.
pub(crate) fn preferred_free_range(
    free: &[bool],
    rolls_deg: &[f64],
    frame: &AxisFrame,
    preferred: &Vector3,
) -> Option<(usize, usize)> {
    let mut runs = Vec::new();
    let mut i = 0;
    while i < free.len() {
        if free[i] {
            let start = i;
            while i + 1 < free.len() && free[i + 1] {
                i += 1;
            }
            runs.push((start, i));
        }
        i += 1;
    }
    let longest = runs.iter().map(|r| r.1 - r.0).max()?;
    let score = |r: &(usize, usize)| {
        let mid = (rolls_deg[r.0] + rolls_deg[r.1]) / 2.0;
        frame.approach(mid.to_radians()).dot(preferred)
    };
    runs.into_iter()
        .filter(|r| r.1 - r.0 + 1 >= longest)
        .max_by(|a, b| score(a).total_cmp(&score(b)))
}

/// What the sweep found.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepResult {
    /// The rolls tried, degrees.
    pub rolls_deg: Vec<f64>,
    /// Whether each roll is collision-free.
    pub free: Vec<bool>,
    /// The largest contiguous free range, degrees (first, last), if any roll is free.
    pub free_range_deg: Option<(f64, f64)>,
    /// The chosen roll, degrees: the middle of that range (or the nearest free roll tried, in the
    /// rare case that the exact middle collides). `None` when no roll is free.
    pub roll_deg: Option<f64>,
    /// The widest of the checked openings (metres) at which the hand fits at the chosen roll.
    pub opening_m: Option<f64>,
    /// The hand pose at the chosen roll (at roll 0 when none is free): hand frame → cloud frame.
    pub tcp: Iso3,
    /// Approach direction (hand +z) of that pose.
    pub approach: Vector3,
    /// Number of obstacle points the checks looked at.
    pub n_candidates: usize,
}

/// Stage 4: rotates the hand about the axis of `frame` through the rolls of `settings` and picks the
/// middle of the largest collision-free range. A roll is free when one of `hands` fits there (the
/// widest first). `obstacles` hold all objects (the grasped one labelled `own`), `table` the
/// supporting plane (normal up) if known.
pub fn sweep(
    frame: &AxisFrame,
    hands: &PlannerHands,
    obstacles: &ObstacleSet,
    own: Option<u32>,
    table: Option<&Plane>,
    settings: &PoseSettings,
) -> SweepResult {
    let checker = OpeningsChecker::new(hands, *frame, obstacles, own, table, &settings.collision);
    let rolls_deg = settings.rolls_deg();
    let mut recent = Vec::new();
    let fits: Vec<Option<usize>> = rolls_deg
        .iter()
        .map(|r| checker.fit_hinted(r.to_radians(), &mut recent))
        .collect();
    let free: Vec<bool> = fits.iter().map(Option::is_some).collect();
    let range = match settings.preferred_approach {
        Some(p) => preferred_free_range(&free, &rolls_deg, frame, &p),
        None => largest_free_range(&free),
    };
    let free_range_deg = range.map(|(a, b)| (rolls_deg[a], rolls_deg[b]));
    let chosen = range.map(|(a, b)| {
        let mid = (rolls_deg[a] + rolls_deg[b]) / 2.0;
        match (a == b, checker.fit(mid.to_radians())) {
            (true, _) => (mid, fits[a]),
            (false, Some(k)) => (mid, Some(k)),
            (false, None) => (rolls_deg[(a + b) / 2], fits[(a + b) / 2]),
        }
    });
    let roll_deg = chosen.map(|c| c.0);
    let opening_m = chosen
        .and_then(|c| c.1)
        .and_then(|k| hands.openings.get(k).copied());
    let roll = roll_deg.unwrap_or(0.0).to_radians();
    SweepResult {
        rolls_deg,
        free,
        free_range_deg,
        roll_deg,
        opening_m,
        tcp: frame.hand_pose(roll),
        approach: frame.approach(roll),
        n_candidates: checker.n_candidates(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::gripper::GripperSpec;

    #[test]
    fn frame_convention() {
        let f = AxisFrame::new(
            &Point3::new(0.0, -0.03, 0.05),
            &Point3::new(0.0, 0.03, 0.05),
            &Vector3::z(),
        )
        .unwrap();
        assert!(
            (f.z0 - (-Vector3::z())).norm() < 1e-12,
            "roll 0 approaches from above"
        );
        assert!((f.approach(std::f64::consts::FRAC_PI_2) - f.x0).norm() < 1e-12);
        let pose = f.hand_pose(0.3);
        assert!((pose.rotation * Vector3::y() - f.axis).norm() < 1e-12);
        assert!((pose.rotation * Vector3::z() - f.approach(0.3)).norm() < 1e-12);
        assert!((pose.translation.vector - Vector3::new(0.0, 0.0, 0.05)).norm() < 1e-12);
        let vertical = AxisFrame::new(&Point3::origin(), &Point3::new(0.0, 0.0, 1.0), &Vector3::z()).unwrap();
        assert!(vertical.z0.dot(&vertical.axis).abs() < 1e-12);
        assert!(AxisFrame::new(&Point3::origin(), &Point3::origin(), &Vector3::z()).is_none());
    }

    #[test]
    fn largest_range_and_ties() {
        assert_eq!(largest_free_range(&[false, false]), None);
        assert_eq!(largest_free_range(&[]), None);
        assert_eq!(
            largest_free_range(&[true, true, false, true, true, true, false]),
            Some((3, 5))
        );
        // Two runs of equal length: the one nearer the middle wins.
        assert_eq!(
            largest_free_range(&[true, true, false, false, false, true, true, false, false]),
            Some((5, 6))
        );
        assert_eq!(largest_free_range(&[true; 37]), Some((0, 36)));
    }

    #[test]
    fn default_sweep_has_37_rolls() {
        let r = PoseSettings::default().rolls_deg();
        assert_eq!(r.len(), 37);
        assert_eq!((r[0], r[18], r[36]), (-90.0, 0.0, 90.0));
        assert!(
            PoseSettings {
                roll_step_deg: 0.0,
                ..Default::default()
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn roll_checker_matches_the_general_check() {
        let g = GripperSpec::default_hand();
        let hand = HandModel::new(&g, 0.065, 0.001);
        // A wall of points at x = +0.06 beside the grasp axis (along y). Here x0 = y × (−z) = −x, so
        // positive rolls approach along −x and put the palm and wrist on the wall's side.
        let wall: Vec<Point3> = (0..40)
            .flat_map(|i| (0..40).map(move |j| Point3::new(0.06, -0.1 + i as f64 * 0.005, j as f64 * 0.005)))
            .collect();
        let settings = CollisionSettings::default();
        let obstacles = ObstacleSet::new([(1u32, wall.as_slice())], &settings);
        let table = Plane {
            normal: Vector3::z(),
            offset: 0.0,
        };
        let frame = AxisFrame::new(
            &Point3::new(0.0, -0.03, 0.06),
            &Point3::new(0.0, 0.03, 0.06),
            &Vector3::z(),
        )
        .unwrap();
        let checker = RollChecker::new(&hand, frame, &obstacles, Some(0), Some(&table), &settings);
        for k in -18..=18 {
            let roll = (k as f64 * 5.0).to_radians();
            let general = crate::grasp::collision::hand_collides(
                &hand,
                &frame.hand_pose(roll),
                &obstacles,
                Some(0),
                Some(&table),
                &settings,
            );
            assert_eq!(checker.collides(roll), general, "roll {}", k * 5);
        }
        let hands = PlannerHands {
            openings: vec![0.065],
            hands: vec![hand.clone()],
        };
        let res = sweep(
            &frame,
            &hands,
            &obstacles,
            Some(0),
            Some(&table),
            &PoseSettings::default(),
        );
        let roll = res.roll_deg.expect("some roll is free");
        assert!(
            roll < 0.0,
            "the wall on +x0 pushes the hand to negative rolls, got {roll}"
        );
    }
}

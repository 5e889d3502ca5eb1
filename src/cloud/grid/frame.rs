//! The cell frame of a point set: which cell a point lies in (`floor(p / cell)` per axis), cell
//! coordinates relative to the smallest occupied cell, and the linear keys (x fastest) that the
//! grid sorts, groups and looks cells up by.

use super::{MAX_POINTS, is_finite_point};
use crate::math::Point3;
use rayon::prelude::*;

/// Largest relative cell coordinate per axis (21 bits, so a linear key fits 63 bits).
pub(super) const AXIS_MAX: i64 = (1 << 21) - 1;

/// Points per parallel task of the passes over a whole input: [`super::map_cell_groups`]'s records and
/// the cell frame's bounds.
pub(super) const RECORDS_PER_TASK: usize = 16_384;

/// `floor(t)` as an integer, saturating for huge values. Written out because `f64::floor` is a
/// library call on baseline x86-64 (no SSE4.1) and was the largest cost of building a grid.
#[inline]
pub(super) fn floor_i64(t: f64) -> i64 {
    let i = t as i64;
    i.saturating_sub((t < i as f64) as i64)
}

/// Integer cell coordinates of a point (saturating for huge values).
#[inline]
pub(super) fn cell_coords(p: &Point3, inv_cell: f64) -> [i64; 3] {
    [
        floor_i64(p.x * inv_cell),
        floor_i64(p.y * inv_cell),
        floor_i64(p.z * inv_cell),
    ]
}

/// Per-axis lower and upper bounds of the finite points of `points` (infinities when none).
fn finite_bounds(points: &[Point3]) -> ([f64; 3], [f64; 3]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        if !is_finite_point(p) {
            continue;
        }
        // Plain comparisons (the values are finite): cheaper than f64::min's NaN rules.
        for a in 0..3 {
            let v = p[a];
            lo[a] = if v < lo[a] { v } else { lo[a] };
            hi[a] = if v > hi[a] { v } else { hi[a] };
        }
    }
    (lo, hi)
}

/// The mapping from cell coordinates to linear keys for one point set.
#[derive(Debug, Clone, Copy)]
pub(super) struct CellFrame {
    /// 1 / cell side, 1/m.
    pub(super) inv_cell: f64,
    /// Cell coordinates of the smallest occupied cell.
    pub(super) base: [i64; 3],
    /// Cells per axis of the frame (each at most [`AXIS_MAX`] + 1).
    pub(super) dims: [i64; 3],
    /// True when no axis had to be clamped (every occupied cell has its own key).
    pub(super) exact: bool,
}

impl CellFrame {
    /// The frame of the finite points among the first [`MAX_POINTS`] of `points`, or `None` when
    /// there are none. (The bounding box is taken in floating point and only its corners are
    /// floored: `floor` is monotonic, so this equals the range of the points' cells.)
    pub(super) fn of(points: &[Point3], inv_cell: f64) -> Option<CellFrame> {
        // Bounds of chunks in parallel, merged (min and max are exact, so the order of the
        // merge does not matter).
        let (lo, hi) = points[..points.len().min(MAX_POINTS)]
            .par_chunks(RECORDS_PER_TASK)
            .map(finite_bounds)
            .reduce(
                || ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
                |(alo, ahi), (blo, bhi)| {
                    (
                        std::array::from_fn(|a| alo[a].min(blo[a])),
                        std::array::from_fn(|a| ahi[a].max(bhi[a])),
                    )
                },
            );
        if lo[0] > hi[0] {
            return None;
        }
        let clo = cell_coords(&Point3::from(lo), inv_cell);
        let chi = cell_coords(&Point3::from(hi), inv_cell);
        let mut dims = [1i64; 3];
        let mut exact = true;
        for a in 0..3 {
            let span = chi[a].saturating_sub(clo[a]);
            if span > AXIS_MAX {
                exact = false;
            }
            dims[a] = span.min(AXIS_MAX) + 1;
        }
        Some(CellFrame {
            inv_cell,
            base: clo,
            dims,
            exact,
        })
    }

    /// Relative cell coordinates of a point, not clamped (may lie outside `0..dims`).
    #[inline]
    fn relative(&self, p: &Point3) -> [i64; 3] {
        let c = cell_coords(p, self.inv_cell);
        [
            c[0].saturating_sub(self.base[0]),
            c[1].saturating_sub(self.base[1]),
            c[2].saturating_sub(self.base[2]),
        ]
    }

    /// Relative coordinates clamped into the frame.
    #[inline]
    pub(super) fn clamped(&self, p: &Point3) -> [i64; 3] {
        let r = self.relative(p);
        [
            r[0].clamp(0, self.dims[0] - 1),
            r[1].clamp(0, self.dims[1] - 1),
            r[2].clamp(0, self.dims[2] - 1),
        ]
    }

    /// The linear key of the (clamped) cell of a finite point: `key(clamped(p))`, computed without
    /// the clamps when the frame is exact (every finite point of the frame's own set then lies in
    /// range, since the frame spans the floored corners of that set's bounding box). Only for
    /// points of the set the frame was made from.
    #[inline]
    pub(super) fn key_of_member(&self, p: &Point3) -> u64 {
        if !self.exact {
            return self.key(self.clamped(p));
        }
        self.key_and_position_of_member(p).0
    }

    /// [`Self::key_of_member`] of an exact frame, with the point's position inside its cell in
    /// cell units (per axis in [0, 1], single precision).
    #[inline]
    fn key_and_position_of_member(&self, p: &Point3) -> (u64, [f32; 3]) {
        let t = [p.x * self.inv_cell, p.y * self.inv_cell, p.z * self.inv_cell];
        let c = t.map(floor_i64);
        let r = [c[0] - self.base[0], c[1] - self.base[1], c[2] - self.base[2]];
        let key = ((r[2] * self.dims[1] + r[1]) * self.dims[0] + r[0]) as u64;
        (key, [0, 1, 2].map(|a| (t[a] - c[a] as f64) as f32))
    }

    /// Linear key of in-range relative coordinates (x fastest, so a row of x-neighbours is a run
    /// of consecutive keys).
    #[inline]
    pub(super) fn key(&self, r: [i64; 3]) -> u64 {
        ((r[2] * self.dims[1] + r[1]) * self.dims[0] + r[0]) as u64
    }

    /// Relative coordinates of a key.
    #[inline]
    pub(super) fn decode(&self, key: u64) -> [i64; 3] {
        let k = key as i64;
        let x = k % self.dims[0];
        let yz = k / self.dims[0];
        [x, yz % self.dims[1], yz / self.dims[1]]
    }

    /// Number of bits needed for any key of this frame.
    pub(super) fn key_bits(&self) -> u32 {
        let max_key = self.key([self.dims[0] - 1, self.dims[1] - 1, self.dims[2] - 1]);
        64 - max_key.leading_zeros()
    }
}

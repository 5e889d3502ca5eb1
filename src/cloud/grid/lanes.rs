//! The gathered blocks and their eight-lane scans: a cell's block of points copied into one
//! single-precision structure-of-arrays buffer ([`PointGrid::gather`]), then scanned per query
//! point [`BLOCK_LANES`] at a time ([`GatheredBlock::offsets_within`],
//! [`GatheredBlock::distances_within`], [`GatheredBlock::lane_chunks`]). The kernels are safe
//! code, compiled twice (baseline and AVX2) by [`super::with_wide_vectors`], whose dispatch holds
//! the only unsafe call (in the `raw` module).

use super::{PointGrid, with_wide_vectors};
use std::ops::Range;

impl PointGrid {
    /// Offset of a position from the lower corner of the occupied cells, single precision, metres:
    /// the frame of the grid's single-precision copy of the positions, which [`Self::gather`]
    /// copies into blocks. Offsets within a metre of that corner are exact to about 0.1 µm.
    #[inline]
    pub(crate) fn offset_of(&self, p: &[f64; 3]) -> [f32; 3] {
        let o = self.origin;
        [(p[0] - o[0]) as f32, (p[1] - o[1]) as f32, (p[2] - o[2]) as f32]
    }
}

/// Total number of slots in `ranges`.
fn range_len(ranges: &[Range<usize>]) -> usize {
    ranges.iter().map(|r| r.len()).sum()
}

/// Output of [`GatheredBlock::offsets_within`]: offsets (metres) and squared distances (m²) in
/// structure-of-arrays form; only the first `count` entries (its return value) are meaningful.
#[derive(Debug, Clone, Default)]
pub(crate) struct OffsetsWithin {
    /// x offsets from the query, metres.
    pub x: Vec<f32>,
    /// y offsets from the query, metres.
    pub y: Vec<f32>,
    /// z offsets from the query, metres.
    pub z: Vec<f32>,
    /// Squared distances from the query, m².
    pub d2: Vec<f32>,
}

/// The points of a block of cells copied into one contiguous single-precision buffer (offsets
/// from the grid's origin, structure of arrays, padded with far-away points to a multiple of
/// [`BLOCK_LANES`]), so that the queries of all the points of one cell scan it without per-cell-row
/// overhead. The entries keep the order of the slot ranges they were gathered from.
#[derive(Debug, Clone, Default)]
pub(crate) struct GatheredBlock {
    /// Coordinates; the first `padded` entries are the block, the rest (at least
    /// [`BLOCK_LANES`] more) scratch for the gather's whole-chunk copies.
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    n: usize,
    /// `n` rounded up to a multiple of [`BLOCK_LANES`].
    padded: usize,
}

/// Coordinate of the padding entries: far beyond any query bound, finite so that squared
/// distances stay finite (never NaN) in single precision.
pub(super) const FAR_AWAY: f32 = 1.0e15;

/// Width of the chunks in which the block scans run (eight `f32` lanes: one AVX register, two SSE
/// ones); a gathered block is padded to a multiple of it.
pub(crate) const BLOCK_LANES: usize = 8;

/// One chunk of a block scan: a value per lane.
pub(crate) type Lanes = [f32; BLOCK_LANES];

impl GatheredBlock {
    /// Number of gathered points (padding excluded).
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.n
    }

    /// The gathered points [`BLOCK_LANES`] at a time as offsets from `q` (an offset as from
    /// [`PointGrid::offset_of`]): `[dx, dy, dz, d²]` in metres and m², single precision. The
    /// padding lies far away (finite, beyond any bound). The one distance loop of the three scans
    /// over a block (these two and the smoothing's one-pass moments).
    #[inline(always)]
    pub(crate) fn lane_chunks(&self, q: [f32; 3]) -> impl Iterator<Item = [Lanes; 4]> + '_ {
        let (x, _) = self.x[..self.padded].as_chunks::<BLOCK_LANES>();
        let (y, _) = self.y[..self.padded].as_chunks::<BLOCK_LANES>();
        let (z, _) = self.z[..self.padded].as_chunks::<BLOCK_LANES>();
        x.iter().zip(y).zip(z).map(move |((x, y), z)| {
            let mut out = [[0.0f32; BLOCK_LANES]; 4];
            for l in 0..BLOCK_LANES {
                let (dx, dy, dz) = (x[l] - q[0], y[l] - q[1], z[l] - q[2]);
                out[0][l] = dx;
                out[1][l] = dy;
                out[2][l] = dz;
                out[3][l] = dx * dx + dy * dy + dz * dz;
            }
            out
        })
    }

    /// Fills `out` with the offsets from `q` (an offset as from [`PointGrid::offset_of`]) and the
    /// squared distances (m², single precision) of the gathered points within `sqrt(bound2)`
    /// metres, in gathered order, and returns their number. Each output is resized to at least the
    /// gathered length + [`BLOCK_LANES`] (entries past the count are scratch). Within a chunk the
    /// compaction has no branches; chunks with no point inside are skipped.
    pub(crate) fn offsets_within(&self, q: [f32; 3], bound2: f32, out: &mut OffsetsWithin) -> usize {
        let cap = self.padded + BLOCK_LANES;
        for v in [&mut out.x, &mut out.y, &mut out.z, &mut out.d2] {
            if v.len() < cap {
                v.resize(cap, 0.0);
            }
        }
        offsets_within_dispatch(self, q, bound2, out)
    }

    /// Like [`Self::offsets_within`] but only the squared distances (m²) that are at most
    /// `bound2`, into `out`, in gathered order; returns their number.
    pub(crate) fn distances_within(&self, q: [f32; 3], bound2: f32, out: &mut Vec<f32>) -> usize {
        let cap = self.padded + BLOCK_LANES;
        if out.len() < cap {
            out.resize(cap, 0.0);
        }
        distances_within_dispatch(self, q, bound2, out)
    }
}

/// Which lanes of `d2` are at most `bound2`, and whether any is.
#[inline(always)]
fn lanes_within(d2: &Lanes, bound2: f32) -> ([bool; BLOCK_LANES], bool) {
    let mut inside = [false; BLOCK_LANES];
    let mut any = false;
    for l in 0..BLOCK_LANES {
        inside[l] = d2[l] <= bound2;
        any |= inside[l];
    }
    (inside, any)
}

with_wide_vectors!(
    fn offsets_within_dispatch(
        block: &GatheredBlock,
        q: [f32; 3],
        bound2: f32,
        out: &mut OffsetsWithin,
    ) -> usize => offsets_within_kernel
);

#[inline(always)]
fn offsets_within_kernel(block: &GatheredBlock, q: [f32; 3], bound2: f32, out: &mut OffsetsWithin) -> usize {
    let cap = block.padded + BLOCK_LANES;
    let (ox, oy, oz, od) = (
        &mut out.x[..cap],
        &mut out.y[..cap],
        &mut out.z[..cap],
        &mut out.d2[..cap],
    );
    let mut m = 0;
    for [dx, dy, dz, d2] in block.lane_chunks(q) {
        let (inside, any) = lanes_within(&d2, bound2);
        if !any {
            continue;
        }
        for l in 0..BLOCK_LANES {
            ox[m] = dx[l];
            oy[m] = dy[l];
            oz[m] = dz[l];
            od[m] = d2[l];
            m += inside[l] as usize;
        }
    }
    m
}

with_wide_vectors!(
    fn distances_within_dispatch(block: &GatheredBlock, q: [f32; 3], bound2: f32, out: &mut [f32]) -> usize
        => distances_within_kernel
);

#[inline(always)]
fn distances_within_kernel(block: &GatheredBlock, q: [f32; 3], bound2: f32, out: &mut [f32]) -> usize {
    let od = &mut out[..block.padded + BLOCK_LANES];
    let mut m = 0;
    for [_, _, _, d2] in block.lane_chunks(q) {
        let (inside, any) = lanes_within(&d2, bound2);
        if !any {
            continue;
        }
        for l in 0..BLOCK_LANES {
            od[m] = d2[l];
            m += inside[l] as usize;
        }
    }
    m
}

impl PointGrid {
    /// Copies the points of the slot `ranges` (e.g. from [`Self::cell_block`]) into `block`, in
    /// range order.
    ///
    /// Ranges are short (a row of three cells, a dozen points): each is copied in whole chunks of
    /// [`BLOCK_LANES`] values, the last one running past the range's end into the next range's
    /// place (overwritten by it) or into the padding (overwritten with `FAR_AWAY`). The grid's
    /// coordinate arrays carry [`BLOCK_LANES`] spare entries at their end for the source side.
    /// A call of `copy_from_slice` per range and axis, as before, spent more time in the calls
    /// than in the copying.
    pub(crate) fn gather(&self, ranges: &[Range<usize>], block: &mut GatheredBlock) {
        let n = range_len(ranges);
        let padded = n.div_ceil(BLOCK_LANES) * BLOCK_LANES;
        for v in [&mut block.x, &mut block.y, &mut block.z] {
            if v.len() < padded + BLOCK_LANES {
                v.resize(padded + BLOCK_LANES, FAR_AWAY);
            }
        }
        let mut at = 0;
        for r in ranges {
            for (src, dst) in [
                (&self.sx, &mut block.x),
                (&self.sy, &mut block.y),
                (&self.sz, &mut block.z),
            ] {
                copy_in_chunks(&src[r.start..], &mut dst[at..], r.len());
            }
            at += r.len();
        }
        for v in [&mut block.x, &mut block.y, &mut block.z] {
            v[n..padded].fill(FAR_AWAY);
        }
        block.n = n;
        block.padded = padded;
    }
}

/// Copies the first `len` values of `src` to `dst` in whole chunks of [`BLOCK_LANES`]: up to
/// `BLOCK_LANES - 1` values past `len` are copied too, so both slices must hold `len` rounded up
/// to a multiple of `BLOCK_LANES` (checked: a short slice panics rather than reads or writes out of
/// bounds).
#[inline(always)]
fn copy_in_chunks(src: &[f32], dst: &mut [f32], len: usize) {
    let mut c = 0;
    while c < len {
        dst[c..c + BLOCK_LANES].copy_from_slice(&src[c..c + BLOCK_LANES]);
        c += BLOCK_LANES;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::grid::tests::random_points;
    use crate::math::Point3;

    #[test]
    fn offsets_and_distances_within_match_brute_force() {
        let pts = random_points(2500, 8);
        let grid = PointGrid::new(&pts, 0.03).unwrap();
        let (mut ranges, mut within, mut d2) = (Vec::new(), OffsetsWithin::default(), Vec::new());
        let mut block = GatheredBlock::default();
        let bound = 0.025f32 * 0.025;
        for c in (0..grid.num_cells()).step_by(7) {
            grid.cell_block(c, 1, &mut ranges);
            grid.gather(&ranges, &mut block);
            assert_eq!(block.len(), range_len(&ranges));
            for s in grid.cell_slots(c) {
                let qp = grid.slot_positions()[s];
                let q = grid.offset_of(&qp);
                let m = block.offsets_within(q, bound, &mut within);
                assert_eq!(block.distances_within(q, bound, &mut d2), m);
                let qp = Point3::from(qp);
                let mut brute: Vec<f32> = pts
                    .iter()
                    .map(|p| (p - qp).norm_squared() as f32)
                    .filter(|&d| d <= bound)
                    .collect();
                let mut got = within.d2[..m].to_vec();
                brute.sort_by(f32::total_cmp);
                got.sort_by(f32::total_cmp);
                assert_eq!(got.len(), brute.len());
                for (g, b) in got.iter().zip(&brute) {
                    assert!((g - b).abs() < 2e-8, "{g} vs {b}");
                }
                for j in 0..m {
                    let (x, y, z) = (within.x[j], within.y[j], within.z[j]);
                    assert!((x * x + y * y + z * z - within.d2[j]).abs() < 1e-12);
                }
            }
        }
    }

    #[test]
    fn wide_vector_scans_equal_the_baseline_ones() {
        // On a CPU with AVX2 the dispatching scans run the wide form; the kernels called directly
        // are the baseline form: bit for bit the same.
        let pts = random_points(3000, 9);
        let grid = PointGrid::new(&pts, 0.03).unwrap();
        let (mut ranges, mut block) = (Vec::new(), GatheredBlock::default());
        let (mut a, mut b) = (vec![0.0; 4096], vec![0.0; 4096]);
        let mut wa = OffsetsWithin::default();
        for c in (0..grid.num_cells()).step_by(5) {
            grid.cell_block(c, 1, &mut ranges);
            grid.gather(&ranges, &mut block);
            for s in grid.cell_slots(c) {
                let q = grid.offset_of(&grid.slot_positions()[s]);
                let m = block.distances_within(q, 0.0009, &mut a);
                assert_eq!(m, distances_within_kernel(&block, q, 0.0009, &mut b));
                assert_eq!(a[..m], b[..m]);
                let m = block.offsets_within(q, 0.0009, &mut wa);
                let mut wb = wa.clone();
                assert_eq!(m, offsets_within_kernel(&block, q, 0.0009, &mut wb));
                assert_eq!((&wa.x[..m], &wa.d2[..m]), (&wb.x[..m], &wb.d2[..m]));
            }
        }
    }
}

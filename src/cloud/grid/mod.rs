//! A uniform spatial grid over a point set: occupied cells only, points stored cell by cell.
//!
//! This is the neighbour search of the pre-processing stages. Building it is O(n) (an LSD radix
//! sort of the cell keys); queries look at the 3×3×3 block (or wider rings) of cells around the
//! query. The points of each cell lie contiguously, and the cells of one x-row of a block are
//! consecutive, so a block is nine contiguous slices ([`PointGrid::for_each_block`] walks them for
//! every cell in order). The grid keeps a single-precision structure-of-arrays copy of the
//! positions (offsets from the lower corner of the occupied cells, [`PointGrid::offset_of`]); a
//! cell's block is copied once into a [`GatheredBlock`], which [`GatheredBlock::offsets_within`]
//! and [`GatheredBlock::distances_within`] scan eight lanes at a time (AVX2 when the CPU has it)
//! and compact without branches, for every point of the cell. For the clouds of a table scene
//! (surfaces sampled every few millimetres) this is several times faster than a k-d tree, and
//! queries allocate nothing.
//!
//! Cells are cubes of side `cell_m` (metres, in the cloud's frame) aligned to the origin of that
//! frame: the cell of a point p is `floor(p / cell_m)` per axis. Non-finite points are not stored.
//! Cell coordinates are stored relative to the smallest occupied cell and clamped to 2²¹ − 1 per
//! axis; a cloud wider than that (2 million cells, e.g. 2 km at 1 mm cells) shares its outermost
//! cells between far points, which keeps every query exact (distances are always checked) but slower.
//!
//! The radix sort of the cell keys is written here because none of the allowed crates sorts
//! integer keys in O(n). The voxel filter needs the points grouped by cell but not the cells in
//! order: `map_cell_groups` groups them in parallel by hashed partitions, without a sort.
//!
//! The code, by concern:
//! - this file: [`PointGrid`], its construction and its slot/cell accessors;
//! - `frame`: the cell frame (cell coordinates of a point, linear keys);
//! - `sort`: the cell-key radix sorts (serial, parallel) and the points sorted by cell;
//! - `group`: grouping points by cell without a sort (hashed partitions) or with one;
//! - `lookup`: finding occupied cells (dense table, rows, hash), blocks, rings, `nearest_k`;
//! - `lanes`: the gathered blocks and their eight-lane distance scans (AVX2 when available);
//! - `raw`: all of the grid's unsafe code, behind safe functions that check what they rely on:
//!   the parallel scatter writes and the AVX2 dispatch.

mod frame;
mod group;
mod lanes;
mod lookup;
mod raw;
mod sort;

pub(crate) use group::{CellMember, for_each_cell_group, map_cell_groups};
pub(crate) use lanes::{BLOCK_LANES, GatheredBlock, Lanes, OffsetsWithin};
pub(crate) use raw::with_wide_vectors;
pub(crate) use sort::radix_sort;

use crate::math::Point3;
use frame::CellFrame;
use lanes::FAR_AWAY;
use lookup::{Lookup, build_lookup};
use rayon::prelude::*;
use sort::SortedCells;
use std::ops::Range;

/// Marker of an empty slot in the dense or hashed cell lookup.
const EMPTY: u32 = u32::MAX;
/// Points per parallel task of the neighbour loops over [`PointGrid::cell_chunks`] (enough work
/// to pay for a task, small enough to balance two to sixteen threads on a table scene).
pub(crate) const POINTS_PER_TASK: usize = 512;
/// Slots per parallel task of the gathers that build a grid.
const GATHER_PER_TASK: usize = 8192;
/// Most points a grid holds (indices are stored as `u32`); further points are ignored.
const MAX_POINTS: usize = (u32::MAX - 1) as usize;

/// True when all three coordinates are finite.
#[inline]
pub(crate) fn is_finite_point(p: &Point3) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

/// A uniform grid over the finite points of a slice (see the module docs).
#[derive(Debug, Clone)]
pub(crate) struct PointGrid {
    /// The cell frame of the finite points; `None` when there are none.
    frame: Option<CellFrame>,
    /// Cell side, metres.
    cell_m: f64,
    /// Linear key of each occupied cell, ascending.
    cell_keys: Vec<u64>,
    /// First slot of each occupied cell, then the number of slots (`num_cells() + 1` entries).
    cell_start: Vec<u32>,
    /// Length of the input slice (every slot index is below it).
    input_len: usize,
    /// Input index of the point in each slot (distinct: each finite point has one slot).
    slot_index: Vec<u32>,
    /// Position of the point in each slot, metres.
    slot_pos: Vec<[f64; 3]>,
    /// Lower corner of the occupied cells, metres: the origin of the single-precision offsets.
    origin: [f64; 3],
    /// Offsets from `origin` per slot and axis, single precision, each with [`BLOCK_LANES`]
    /// far-away entries at the end for [`Self::gather`]'s whole-chunk copies.
    sx: Vec<f32>,
    sy: Vec<f32>,
    sz: Vec<f32>,
    /// How occupied cells are found from their key.
    lookup: Lookup,
}

impl PointGrid {
    /// Builds a grid of cubic cells of side `cell_m` metres over the finite points of `points`
    /// (at most 2³² − 2 of them; further points are ignored). Returns `None` when `cell_m` is not
    /// a positive finite number. An input without finite points gives an empty grid.
    pub(crate) fn new(points: &[Point3], cell_m: f64) -> Option<PointGrid> {
        if !(cell_m.is_finite() && cell_m > 0.0) {
            return None;
        }
        let empty = PointGrid {
            frame: None,
            cell_m,
            cell_keys: Vec::new(),
            cell_start: vec![0],
            input_len: points.len(),
            slot_index: Vec::new(),
            slot_pos: Vec::new(),
            origin: [0.0; 3],
            sx: Vec::new(),
            sy: Vec::new(),
            sz: Vec::new(),
            lookup: Lookup::Dense(Vec::new()),
        };
        let Some(frame) = CellFrame::of(points, 1.0 / cell_m) else {
            return Some(empty);
        };
        let sorted = SortedCells::build(points, &frame);
        let m = sorted.len();
        // Each cell's run starts where the key changes: found in parallel (rayon keeps the order).
        let mut cell_start: Vec<u32> = (0..m)
            .into_par_iter()
            .with_min_len(GATHER_PER_TASK)
            .filter(|&i| i == 0 || sorted.get(i).0 != sorted.get(i - 1).0)
            .map(|i| i as u32)
            .collect();
        let cell_keys: Vec<u64> = cell_start
            .par_iter()
            .with_min_len(GATHER_PER_TASK)
            .map(|&i| sorted.get(i as usize).0)
            .collect();
        cell_start.push(m as u32);
        // The gathers in parallel (rayon keeps the order).
        let slot_index: Vec<u32> = (0..m)
            .into_par_iter()
            .with_min_len(GATHER_PER_TASK)
            .map(|i| sorted.get(i).1)
            .collect();
        drop(sorted);
        let slot_pos: Vec<[f64; 3]> = slot_index
            .par_iter()
            .with_min_len(GATHER_PER_TASK)
            .map(|&i| {
                let p = &points[i as usize];
                [p.x, p.y, p.z]
            })
            .collect();
        let lookup = build_lookup(&frame, &cell_keys, m);
        let origin = [
            frame.base[0] as f64 * cell_m,
            frame.base[1] as f64 * cell_m,
            frame.base[2] as f64 * cell_m,
        ];
        let origin = if origin.iter().all(|v| v.is_finite()) {
            origin
        } else {
            slot_pos[0]
        };
        // Each axis with BLOCK_LANES spare entries at the end, for `gather`'s whole-chunk copies.
        let axis = |a: usize| -> Vec<f32> {
            let mut v: Vec<f32> = slot_pos
                .par_iter()
                .with_min_len(GATHER_PER_TASK)
                .map(|p| (p[a] - origin[a]) as f32)
                .collect();
            v.extend([FAR_AWAY; BLOCK_LANES]);
            v
        };
        let (sx, sy, sz) = (axis(0), axis(1), axis(2));
        Some(PointGrid {
            frame: Some(frame),
            cell_m,
            cell_keys,
            cell_start,
            input_len: points.len(),
            slot_index,
            slot_pos,
            origin,
            sx,
            sy,
            sz,
            lookup,
        })
    }

    /// Builds a grid whose cell size is chosen from the data so that an occupied cell holds about
    /// `target_per_cell` points on average (two passes: a first grid sized from the bounding box,
    /// then one rescaled assuming a surface-like cloud, where occupancy grows with the square of the
    /// cell size). Returns `None` when `target_per_cell` is not positive and finite.
    pub(crate) fn with_occupancy(points: &[Point3], target_per_cell: f64) -> Option<PointGrid> {
        if !(target_per_cell.is_finite() && target_per_cell > 0.0) {
            return None;
        }
        let cell = initial_cell_size(points, target_per_cell);
        let first = PointGrid::new(points, cell)?;
        if first.num_cells() == 0 {
            return Some(first);
        }
        let occupancy = first.len() as f64 / first.num_cells() as f64;
        let factor = (target_per_cell / occupancy).sqrt().clamp(0.125, 8.0);
        if (factor - 1.0).abs() < 0.2 {
            return Some(first);
        }
        PointGrid::new(points, cell * factor)
    }

    /// Cell side, metres.
    pub(crate) fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Number of points stored (the finite ones).
    pub(crate) fn len(&self) -> usize {
        self.slot_index.len()
    }

    /// True when no point is stored.
    #[cfg(test)]
    pub(crate) fn is_empty(&self) -> bool {
        self.slot_index.is_empty()
    }

    /// Number of occupied cells.
    pub(crate) fn num_cells(&self) -> usize {
        self.cell_keys.len()
    }

    /// The slots (positions in [`Self::slot_positions`]) of the points of occupied cell `cell`
    /// (`cell < num_cells()`).
    pub(crate) fn cell_slots(&self, cell: usize) -> Range<usize> {
        self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize
    }

    /// [`Self::cell_chunks`] with each chunk's part of `per_slot` (a slice with one entry per slot,
    /// `len()` long): `(cells, first slot, the chunk's slots of per_slot)`, in cell order, so that
    /// parallel tasks each fill their own slots and the whole is in slot order.
    ///
    /// # Panics
    /// When `per_slot` is shorter than the grid.
    pub(crate) fn chunk_parts<'a, T>(
        &self,
        per_slot: &'a mut [T],
        points_per_chunk: usize,
    ) -> Vec<(Range<usize>, usize, &'a mut [T])> {
        let mut parts = Vec::new();
        let mut rest = per_slot;
        for cells in self.cell_chunks(points_per_chunk) {
            let first = self.cell_slots(cells.start).start;
            let n_slots = self.cell_slots(cells.end - 1).end - first;
            let (part, tail) = std::mem::take(&mut rest).split_at_mut(n_slots);
            parts.push((cells, first, part));
            rest = tail;
        }
        parts
    }

    /// Consecutive runs of occupied cells holding at least `points_per_chunk` points each (the
    /// last run may hold fewer), covering every cell once, in cell order: the units of work of the
    /// parallel neighbour loops. Each run's slots are contiguous, so results gathered per run in
    /// slot order and concatenated are in slot order.
    pub(crate) fn cell_chunks(&self, points_per_chunk: usize) -> Vec<Range<usize>> {
        let target = points_per_chunk.max(1);
        let mut chunks = Vec::with_capacity(self.len() / target + 1);
        let mut start = 0;
        for c in 0..self.num_cells() {
            if (self.cell_start[c + 1] - self.cell_start[start]) as usize >= target {
                chunks.push(start..c + 1);
                start = c + 1;
            }
        }
        if start < self.num_cells() {
            chunks.push(start..self.num_cells());
        }
        chunks
    }

    /// Point positions in slot order (cell by cell), metres.
    pub(crate) fn slot_positions(&self) -> &[[f64; 3]] {
        &self.slot_pos
    }

    /// Index into the input slice of the point in each slot.
    pub(crate) fn slot_indices(&self) -> &[u32] {
        &self.slot_index
    }

    /// Writes `value(s)` to `out[slot_indices()[s]]` for every slot `s`, chunks of slots in
    /// parallel (each input point has at most one slot, so the writes never meet); the other
    /// entries of `out` are left as they are.
    ///
    /// # Panics
    /// When `out` is shorter than the input the grid was built on (checked before anything is
    /// written), or when `value` panics.
    pub(crate) fn scatter_to_input<T: Send>(&self, out: &mut [T], value: impl Fn(usize) -> T + Sync) {
        assert!(
            out.len() >= self.input_len,
            "scatter_to_input: `out` holds {} values, the grid's input {}",
            out.len(),
            self.input_len
        );
        raw::scatter_distinct(out, &self.slot_index, GATHER_PER_TASK, value);
    }
}

/// Squared distance between a stored position and a point.
#[inline]
pub(crate) fn dist2(a: &[f64; 3], b: &Point3) -> f64 {
    let dx = a[0] - b.x;
    let dy = a[1] - b.y;
    let dz = a[2] - b.z;
    dx * dx + dy * dy + dz * dz
}

/// A first cell size for [`PointGrid::with_occupancy`]: the edge of a cube holding
/// `target_per_cell` points if the finite points filled their bounding box's largest face.
fn initial_cell_size(points: &[Point3], target_per_cell: f64) -> f64 {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut n = 0usize;
    for p in points.iter().take(MAX_POINTS).filter(|p| is_finite_point(p)) {
        n += 1;
        for a in 0..3 {
            lo[a] = lo[a].min(p[a]);
            hi[a] = hi[a].max(p[a]);
        }
    }
    if n == 0 {
        return 1.0;
    }
    let mut ext = [hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]];
    ext.sort_by(f64::total_cmp);
    let area = ext[1] * ext[2];
    let cell = (area * target_per_cell / n as f64).sqrt();
    if cell.is_finite() && cell > 0.0 {
        cell.max(1e-9)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `n` points in a 1 m × 1 m × 0.1 m box around the origin, from `seed`.
    pub(super) fn random_points(n: usize, seed: u64) -> Vec<Point3> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| {
                Point3::new(
                    rng.random_range(-0.5..0.5),
                    rng.random_range(-0.5..0.5),
                    rng.random_range(0.0..0.1),
                )
            })
            .collect()
    }

    #[test]
    fn chunk_parts_cover_the_slots_in_order() {
        let pts = random_points(20_000, 4);
        let grid = PointGrid::new(&pts, 0.02).unwrap();
        let mut per_slot: Vec<usize> = (0..grid.len()).collect();
        let parts = grid.chunk_parts(&mut per_slot, 1000);
        assert_eq!(parts.len(), grid.cell_chunks(1000).len());
        let mut next = 0;
        for (cells, first, part) in parts {
            assert_eq!(first, next);
            assert_eq!(first, grid.cell_slots(cells.start).start);
            assert_eq!(first + part.len(), grid.cell_slots(cells.end - 1).end);
            assert!(part.iter().enumerate().all(|(k, &s)| s == first + k));
            next += part.len();
        }
        assert_eq!(next, grid.len());
    }

    #[test]
    fn scatter_to_input_writes_each_point_at_its_index() {
        let mut pts = random_points(30_000, 9);
        pts[17] = Point3::new(f64::NAN, 0.0, 0.0);
        let grid = PointGrid::new(&pts, 0.02).unwrap();
        let mut out = vec![usize::MAX; pts.len() + 3];
        grid.scatter_to_input(&mut out, |s| s);
        for (s, &i) in grid.slot_indices().iter().enumerate() {
            assert_eq!(out[i as usize], s);
        }
        assert_eq!(out[17], usize::MAX, "a non-finite point has no slot");
        assert!(out[pts.len()..].iter().all(|&v| v == usize::MAX));
        let result = std::panic::catch_unwind(|| grid.scatter_to_input(&mut [0usize; 10], |s| s));
        assert!(result.is_err(), "a short output is refused");
    }

    #[test]
    fn huge_extents_and_bad_input_do_not_panic() {
        let pts = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1e12, -1e12, 5.0),
            Point3::new(f64::NAN, 0.0, 0.0),
            Point3::new(0.001, 0.0, 0.0),
            Point3::new(f64::INFINITY, 0.0, 0.0),
        ];
        let grid = PointGrid::new(&pts, 0.01).unwrap();
        assert_eq!(grid.len(), 3);
        let mut knn = Vec::new();
        grid.nearest_k(&Point3::origin(), 3, 0.01, &mut knn);
        assert_eq!(knn.iter().map(|e| e.1).collect::<Vec<_>>(), vec![0, 3]);
        grid.nearest_k(&Point3::origin(), 3, 1.0, &mut knn);
        assert_eq!(knn.iter().map(|e| e.1).collect::<Vec<_>>(), vec![0, 3]);
        let mut ranges = Vec::new();
        assert!(grid.any_within(&Point3::new(1e12, -1e12, 5.0), 0.0, &mut ranges));
        assert!(!grid.any_within(&Point3::new(1e12, -1e12, 5.1), 0.01, &mut ranges));
        assert!(PointGrid::new(&pts, 0.0).is_none());
        assert!(PointGrid::new(&pts, f64::NAN).is_none());
        assert!(PointGrid::new(&[], 0.1).unwrap().is_empty());
        let mut groups = 0;
        for_each_cell_group(&pts, 0.01, |_| groups += 1);
        assert_eq!(
            groups, 2,
            "origin and 1 mm share a cell; the far point has its own"
        );
    }

    #[test]
    fn occupancy_sizing_lands_near_target() {
        // A plane sampled every 2 mm.
        let pts: Vec<Point3> = (0..200)
            .flat_map(|i| (0..200).map(move |j| Point3::new(i as f64 * 0.002, j as f64 * 0.002, 0.0)))
            .collect();
        let grid = PointGrid::with_occupancy(&pts, 16.0).unwrap();
        let occ = grid.len() as f64 / grid.num_cells() as f64;
        assert!((8.0..32.0).contains(&occ), "occupancy {occ}");
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 32,
            rng_seed: proptest::test_runner::RngSeed::Fixed(18),
            failure_persistence: None,
            ..Default::default()
        })]

        /// Every finite input point has exactly one slot, in its own cell; the cells are sorted
        /// by key and hold their points in index order; the scatter back to input order is the
        /// inverse of the slots.
        #[test]
        fn slots_are_the_finite_points_cell_by_cell(
            seed in proptest::prelude::any::<u64>(),
            n in 0usize..2000,
            cell in 0.003f64..0.2,
            holes in proptest::collection::vec(0usize..2000, 0..5),
        ) {
            let mut pts = random_points(n, seed);
            for h in holes.into_iter().filter(|&h| h < n) {
                pts[h] = Point3::new(0.0, f64::NAN, 0.0);
            }
            let grid = PointGrid::new(&pts, cell).unwrap();
            let finite: Vec<u32> = (0..n as u32).filter(|&i| is_finite_point(&pts[i as usize])).collect();
            let mut slots = grid.slot_indices().to_vec();
            slots.sort_unstable();
            proptest::prop_assert_eq!(&slots, &finite);
            let cell_of = |i: u32| {
                let p = pts[i as usize];
                [p.z, p.y, p.x].map(|v| (v * (1.0 / cell)).floor() as i64)
            };
            let mut previous = None;
            for c in 0..grid.num_cells() {
                let members = &grid.slot_indices()[grid.cell_slots(c)];
                proptest::prop_assert!(!members.is_empty());
                proptest::prop_assert!(members.windows(2).all(|w| w[0] < w[1]));
                proptest::prop_assert!(members.iter().all(|&i| cell_of(i) == cell_of(members[0])));
                proptest::prop_assert!(previous < Some(cell_of(members[0])));
                previous = Some(cell_of(members[0]));
            }
            for (s, &i) in grid.slot_indices().iter().enumerate() {
                let p = pts[i as usize];
                proptest::prop_assert_eq!(grid.slot_positions()[s], [p.x, p.y, p.z]);
            }
            let mut back = vec![usize::MAX; n];
            grid.scatter_to_input(&mut back, |s| s);
            for (i, &s) in back.iter().enumerate() {
                if s == usize::MAX {
                    proptest::prop_assert!(!is_finite_point(&pts[i]));
                } else {
                    proptest::prop_assert_eq!(grid.slot_indices()[s] as usize, i);
                }
            }
        }
    }
}

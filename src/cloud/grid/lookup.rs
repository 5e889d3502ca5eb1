//! Finding occupied cells and the points near a query: the three cell lookups (a dense table
//! per key, per-row runs of the sorted keys, or a hash table, by the frame's size), the slot
//! ranges of blocks and rings of cells, the sliding cursors of [`PointGrid::for_each_block`],
//! and the exact queries [`PointGrid::any_within`] and [`PointGrid::nearest_k`].

use super::frame::{AXIS_MAX, CellFrame, floor_i64};
use super::{EMPTY, PointGrid, dist2, is_finite_point};
use crate::math::Point3;
use std::ops::Range;

/// How occupied cells are found from their key.
#[derive(Debug, Clone)]
pub(super) enum Lookup {
    /// One entry per possible key (used when the frame is small).
    Dense(Vec<u32>),
    /// Per x-row of the frame (index `z * dims[1] + y`), the first occupied cell of that row or a
    /// later one: the occupied cells of row `r` are `starts[r]..starts[r + 1]`, ascending in x
    /// (used when the frame has too many cells for `Dense` but not too many rows).
    Rows(Vec<u32>),
    /// Open addressing with linear probing, `(key, cell)`; `cell == EMPTY` marks a free slot.
    Hash { table: Vec<(u64, u32)>, shift: u32 },
}

impl PointGrid {
    /// Finds an occupied cell by relative coordinates.
    #[inline]
    fn find(&self, frame: &CellFrame, r: [i64; 3]) -> Option<usize> {
        let key = frame.key(r);
        match &self.lookup {
            Lookup::Dense(d) => {
                let c = d[key as usize];
                (c != EMPTY).then_some(c as usize)
            }
            Lookup::Rows(_) => unreachable!("push_row searches the rows itself"),
            Lookup::Hash { table, shift } => {
                let mask = table.len() - 1;
                let mut h = hash_slot(key, *shift);
                loop {
                    let (k, c) = table[h];
                    if c == EMPTY {
                        return None;
                    }
                    if k == key {
                        return Some(c as usize);
                    }
                    h = (h + 1) & mask;
                }
            }
        }
    }

    /// Calls `f(cell, ranges)` for each cell of `cells` in order with the slot ranges of its 3×3×3
    /// block, the same ranges in the same order as [`Self::cell_block`] with reach 1 gives.
    ///
    /// Cells are visited in key order, so the first cell of each of the block's nine x-rows only
    /// moves forward: nine cursors into the sorted cell keys replace the per-row lookups (whose
    /// random accesses into the lookup table were the largest cost of the neighbour loops when
    /// cells hold few points). A grid with shared cells falls back to [`Self::cell_block`].
    pub(crate) fn for_each_block(&self, cells: Range<usize>, mut f: impl FnMut(usize, &[Range<usize>])) {
        let mut ranges = Vec::with_capacity(9);
        let Some(frame) = self.frame.filter(|fr| fr.exact) else {
            for c in cells {
                self.cell_block(c, 1, &mut ranges);
                f(c, &ranges);
            }
            return;
        };
        let keys = &self.cell_keys;
        let d = frame.dims;
        let mut cursors = [usize::MAX; 9];
        for c in cells {
            let [x, y, z] = frame.decode(keys[c]);
            let (x0, x1) = ((x - 1).max(0), (x + 1).min(d[0] - 1));
            ranges.clear();
            for (j, cursor) in cursors.iter_mut().enumerate() {
                let (yy, zz) = (y + (j % 3) as i64 - 1, z + (j / 3) as i64 - 1);
                if yy < 0 || yy >= d[1] || zz < 0 || zz >= d[2] {
                    continue;
                }
                let (lo, hi) = (frame.key([x0, yy, zz]), frame.key([x1, yy, zz]));
                if *cursor == usize::MAX {
                    *cursor = keys.partition_point(|&k| k < lo);
                }
                while *cursor < keys.len() && keys[*cursor] < lo {
                    *cursor += 1;
                }
                let mut last = *cursor;
                while last < keys.len() && keys[last] <= hi {
                    last += 1;
                }
                if last > *cursor {
                    ranges.push(self.cell_start[*cursor] as usize..self.cell_start[last] as usize);
                }
            }
            f(c, &ranges);
        }
    }

    /// Appends to `out` the slot range of the occupied cells of one x-row `x0..=x1` at (y, z)
    /// (in-range coordinates; the cells of a row are consecutive in slot order).
    #[inline]
    fn push_row(&self, frame: &CellFrame, x0: i64, x1: i64, y: i64, z: i64, out: &mut Vec<Range<usize>>) {
        if let Lookup::Rows(starts) = &self.lookup {
            // The row's cells are consecutive and sorted: two binary searches among them.
            let row = (z * frame.dims[1] + y) as usize;
            let (a, b) = (starts[row] as usize, starts[row + 1] as usize);
            let keys = &self.cell_keys[a..b];
            let (lo, hi) = (frame.key([x0, y, z]), frame.key([x1, y, z]));
            let first = a + keys.partition_point(|&k| k < lo);
            let end = a + keys.partition_point(|&k| k <= hi);
            if first < end {
                out.push(self.cell_start[first] as usize..self.cell_start[end] as usize);
            }
            return;
        }
        let mut first = None;
        for x in x0..=x1 {
            if let Some(c) = self.find(frame, [x, y, z]) {
                first = Some(c);
                break;
            }
        }
        let Some(first) = first else {
            return;
        };
        let mut last = first;
        for x in (x0..=x1).rev() {
            if let Some(c) = self.find(frame, [x, y, z]) {
                last = c;
                break;
            }
        }
        out.push(self.cell_start[first] as usize..self.cell_start[last + 1] as usize);
    }

    /// Appends to `out` the slot ranges of the occupied cells within Chebyshev distance `reach`
    /// (in cells) of the cell with relative coordinates `r` (which may lie outside the frame).
    fn block_at(&self, frame: &CellFrame, r: [i64; 3], reach: i64, out: &mut Vec<Range<usize>>) {
        let d = frame.dims;
        let x0 = r[0].saturating_sub(reach).max(0);
        let x1 = r[0].saturating_add(reach).min(d[0] - 1);
        if x0 > x1 {
            return;
        }
        for z in r[2].saturating_sub(reach).max(0)..=r[2].saturating_add(reach).min(d[2] - 1) {
            for y in r[1].saturating_sub(reach).max(0)..=r[1].saturating_add(reach).min(d[1] - 1) {
                self.push_row(frame, x0, x1, y, z, out);
            }
        }
    }

    /// Appends to `out` the slot ranges of the occupied cells at Chebyshev distance exactly
    /// `ring` (ring ≥ 1) from relative coordinates `r`.
    fn ring_at(&self, frame: &CellFrame, r: [i64; 3], ring: i64, out: &mut Vec<Range<usize>>) {
        let d = frame.dims;
        let in_x = |x: i64| (0..d[0]).contains(&x);
        for dz in -ring..=ring {
            let z = r[2].saturating_add(dz);
            if !(0..d[2]).contains(&z) {
                continue;
            }
            for dy in -ring..=ring {
                let y = r[1].saturating_add(dy);
                if !(0..d[1]).contains(&y) {
                    continue;
                }
                if dz.abs() == ring || dy.abs() == ring {
                    let x0 = r[0].saturating_sub(ring).max(0);
                    let x1 = r[0].saturating_add(ring).min(d[0] - 1);
                    if x0 <= x1 {
                        self.push_row(frame, x0, x1, y, z, out);
                    }
                } else {
                    for x in [r[0].saturating_sub(ring), r[0].saturating_add(ring)] {
                        if in_x(x) {
                            self.push_row(frame, x, x, y, z, out);
                        }
                    }
                }
            }
        }
    }

    /// Clears `out` and fills it with the slot ranges of the occupied cells within Chebyshev
    /// distance `reach` (cells) of occupied cell `cell` (including itself). For reach 1 these are
    /// the points that can lie within `cell_m` of any point of the cell.
    pub(crate) fn cell_block(&self, cell: usize, reach: usize, out: &mut Vec<Range<usize>>) {
        out.clear();
        if let Some(frame) = &self.frame {
            let r = frame.decode(self.cell_keys[cell]);
            self.block_at(frame, r, reach.min(AXIS_MAX as usize) as i64, out);
        }
    }

    /// The radius around `q` (an offset as from [`Self::offset_of`], metres) inside which every
    /// stored point lies in the 3×3×3 block of q's cell: one cell plus q's distance to the nearest
    /// face of its own cell, less 1 µm for the single-precision offsets. One cell when cells are
    /// shared (a cloud wider than the key range), where the faces are not known.
    #[inline]
    pub(crate) fn block_radius(&self, q: [f32; 3]) -> f64 {
        let cell = self.cell_m;
        if !self.frame.is_some_and(|f| f.exact) {
            return cell;
        }
        let mut margin = f64::INFINITY;
        for v in q {
            let t = v as f64 / cell;
            let frac = t - floor_i64(t) as f64;
            margin = margin.min(frac.min(1.0 - frac));
        }
        cell + (margin * cell - 1e-6).clamp(0.0, 0.5 * cell)
    }

    /// True when some stored point lies within `radius_m` metres of `query` (boundary included);
    /// false for a non-finite query or radius. Stops at the first such point; `ranges` is scratch
    /// space for the cells' slot ranges, so repeated queries allocate nothing.
    pub(crate) fn any_within(&self, query: &Point3, radius_m: f64, ranges: &mut Vec<Range<usize>>) -> bool {
        let Some(frame) = &self.frame else {
            return false;
        };
        if !(is_finite_point(query) && radius_m.is_finite() && radius_m >= 0.0) {
            return false;
        }
        let reach = (radius_m / self.cell_m).ceil().min(AXIS_MAX as f64) as i64;
        // Clamping is a contraction, so every point within the radius is within `reach` cells of
        // the clamped query (points beyond the frame's edge were clamped the same way).
        ranges.clear();
        self.block_at(frame, frame.clamped(query), reach, ranges);
        let r2 = radius_m * radius_m;
        ranges
            .iter()
            .any(|range| self.slot_pos[range.clone()].iter().any(|p| dist2(p, query) <= r2))
    }

    /// Clears `out` and fills it with up to `k` nearest points to `query` within `max_radius_m`,
    /// as `(squared distance m², index into the input slice)` sorted by distance (ties by index).
    /// Exact: rings of cells are searched until the k-th distance is certified or the radius is
    /// exhausted. A non-finite query finds nothing.
    pub(crate) fn nearest_k(&self, query: &Point3, k: usize, max_radius_m: f64, out: &mut Vec<(f64, usize)>) {
        out.clear();
        let Some(frame) = &self.frame else {
            return;
        };
        if k == 0 || !is_finite_point(query) || max_radius_m.is_nan() || max_radius_m < 0.0 {
            return;
        }
        let max_r2 = max_radius_m * max_radius_m;
        // Clamped like the stored points: distances in clamped cells never exceed true ones, so
        // the ring bounds stay valid.
        let r = frame.clamped(query);
        // Beyond this ring every cell of the frame has been visited.
        let span = (0..3)
            .map(|a| r[a].max((frame.dims[a] - 1).saturating_sub(r[a])))
            .max()
            .unwrap_or(0)
            .max(1);
        let max_ring = ((max_radius_m / self.cell_m).ceil().min(AXIS_MAX as f64) as i64 + 1).min(span);
        let mut ranges = Vec::new();
        let mut best: Vec<(f64, usize)> = Vec::with_capacity(k + 1);
        // Ring 0 and 1 together, then outward. After ring `ring` every unvisited point is at least
        // `ring * cell_m` away (the query may sit anywhere in its own cell).
        self.block_at(frame, r, 1, &mut ranges);
        let mut ring = 1;
        loop {
            for range in ranges.drain(..) {
                for s in range {
                    let d2 = dist2(&self.slot_pos[s], query);
                    if d2 <= max_r2 {
                        insert_best(&mut best, k, (d2, self.slot_index[s] as usize));
                    }
                }
            }
            let certified = (ring as f64 * self.cell_m).powi(2);
            let done = (best.len() == k && best[k - 1].0 <= certified) || certified >= max_r2;
            if done || ring >= max_ring {
                break;
            }
            ring += 1;
            self.ring_at(frame, r, ring, &mut ranges);
        }
        out.extend_from_slice(&best);
    }
}

/// Keeps `best` sorted ascending with at most `k` entries after offering `cand`.
#[inline]
fn insert_best(best: &mut Vec<(f64, usize)>, k: usize, cand: (f64, usize)) {
    if best.len() == k {
        let last = best[k - 1];
        if cand.0 > last.0 || (cand.0 == last.0 && cand.1 >= last.1) {
            return;
        }
        best.pop();
    }
    let mut i = best.len();
    while i > 0 && (best[i - 1].0 > cand.0 || (best[i - 1].0 == cand.0 && best[i - 1].1 > cand.1)) {
        i -= 1;
    }
    best.insert(i, cand);
}

#[inline]
fn hash_slot(key: u64, shift: u32) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> shift) as usize
}

/// The cheapest lookup for the occupied cells `cell_keys` (sorted, distinct) of `frame` over
/// `n_points` points.
pub(super) fn build_lookup(frame: &CellFrame, cell_keys: &[u64], n_points: usize) -> Lookup {
    let total = frame
        .dims
        .iter()
        .try_fold(1u64, |acc, &d| acc.checked_mul(d as u64));
    // A dense table costs 4 bytes per cell of the bounding box; up to 16 cells per point it is
    // still cheap to clear and much faster to query than the hash. Past that, a table of 4 bytes
    // per x-row of the box under the same limit: a row's cells are then found by two short binary
    // searches, not by a hash lookup per cell of the row (most rows of a block are empty or hold
    // a few cells).
    let dense_limit = (16 * n_points as u64 + 65_536).min(1 << 26);
    if let Some(total) = total.filter(|&t| t <= dense_limit) {
        let mut dense = vec![EMPTY; total as usize];
        for (c, &k) in cell_keys.iter().enumerate() {
            dense[k as usize] = c as u32;
        }
        return Lookup::Dense(dense);
    }
    let rows = (frame.dims[1] as u64).checked_mul(frame.dims[2] as u64);
    if let Some(rows) = rows.filter(|&r| r <= dense_limit) {
        // Row by row: the keys are sorted, so each row's cells follow the previous row's.
        let row_len = frame.dims[0] as u64;
        let mut starts = Vec::with_capacity(rows as usize + 1);
        let mut c = 0;
        for r in 0..rows {
            starts.push(c as u32);
            let end = (r + 1) * row_len;
            while c < cell_keys.len() && cell_keys[c] < end {
                c += 1;
            }
        }
        starts.push(cell_keys.len() as u32);
        return Lookup::Rows(starts);
    }
    let size = (cell_keys.len() * 2).next_power_of_two().max(16);
    let shift = 64 - size.trailing_zeros();
    let mut table = vec![(0u64, EMPTY); size];
    for (c, &k) in cell_keys.iter().enumerate() {
        let mut h = hash_slot(k, shift);
        while table[h].1 != EMPTY {
            h = (h + 1) & (size - 1);
        }
        table[h] = (k, c as u32);
    }
    Lookup::Hash { table, shift }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::grid::tests::random_points;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The input indices of the points in the block of `reach` around cell `c`, ascending.
    fn block_members(grid: &PointGrid, c: usize, reach: usize) -> Vec<u32> {
        let mut ranges = Vec::new();
        grid.cell_block(c, reach, &mut ranges);
        let mut found: Vec<u32> = ranges
            .iter()
            .flat_map(|r| grid.slot_indices()[r.clone()].to_vec())
            .collect();
        found.sort_unstable();
        found
    }

    #[test]
    fn sliding_blocks_equal_looked_up_blocks() {
        let mut pts = random_points(4000, 8);
        // A far outlier makes the frame huge (hash lookup), the dense cloud a small one.
        let far = {
            let mut p = pts.clone();
            p.push(Point3::new(40.0, -30.0, 9.0));
            p
        };
        pts.truncate(3000);
        for (cloud, cell, lookup) in [(&pts, 0.02, "dense"), (&pts, 0.004, "rows"), (&far, 0.03, "hash")] {
            let grid = PointGrid::new(cloud, cell).unwrap();
            // The three ways of finding cells, each checked against the sliding cursors.
            let kind = match grid.lookup {
                Lookup::Dense(_) => "dense",
                Lookup::Rows(_) => "rows",
                Lookup::Hash { .. } => "hash",
            };
            assert_eq!(kind, lookup);
            // Reach 2 against the cells' coordinates (every point of the 5×5×5 block, no other).
            let coords = |p: &Point3| [p.x, p.y, p.z].map(|v| (v * (1.0 / cell)).floor() as i64);
            for c in (0..grid.num_cells()).step_by(37) {
                let found = block_members(&grid, c, 2);
                let centre = coords(&cloud[grid.slot_indices()[grid.cell_slots(c).start] as usize]);
                let expected: Vec<u32> = (0..cloud.len() as u32)
                    .filter(|&j| {
                        let q = coords(&cloud[j as usize]);
                        (0..3).all(|a| (q[a] - centre[a]).abs() <= 2)
                    })
                    .collect();
                assert_eq!(found, expected, "{lookup}: cell {c}");
            }
            let mut expected = Vec::new();
            for chunk in grid.cell_chunks(300) {
                let mut seen = Vec::new();
                grid.for_each_block(chunk.clone(), |c, ranges| {
                    grid.cell_block(c, 1, &mut expected);
                    assert_eq!(ranges, &expected[..], "cell {c}");
                    seen.push(c);
                });
                assert_eq!(seen, chunk.collect::<Vec<_>>());
            }
        }
    }

    #[test]
    fn any_within_matches_brute_force() {
        let pts = random_points(2000, 5);
        let grid = PointGrid::new(&pts, 0.02).unwrap();
        let mut ranges = Vec::new();
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..500 {
            let q = Point3::new(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.1..0.2),
            );
            let r = rng.random_range(0.0..0.05);
            let brute = pts.iter().any(|p| dist2(&[p.x, p.y, p.z], &q) <= r * r);
            assert_eq!(grid.any_within(&q, r, &mut ranges), brute, "{q:?} {r}");
        }
        assert!(!grid.any_within(&Point3::new(f64::NAN, 0.0, 0.0), 1.0, &mut ranges));
    }

    #[test]
    fn knn_matches_brute_force_including_sparse_queries() {
        let mut pts = random_points(2000, 2);
        pts.push(Point3::new(3.0, 3.0, 3.0));
        let grid = PointGrid::new(&pts, 0.02).unwrap();
        let mut out = Vec::new();
        for q in pts
            .iter()
            .step_by(101)
            .chain([Point3::new(3.0, 3.0, 3.0), Point3::new(-2.0, 0.0, 9.0)].iter())
        {
            grid.nearest_k(q, 7, f64::INFINITY, &mut out);
            let mut brute: Vec<(f64, usize)> =
                (0..pts.len()).map(|i| ((pts[i] - q).norm_squared(), i)).collect();
            brute.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            brute.truncate(7);
            assert_eq!(out, brute);
        }
    }

    #[test]
    fn cell_blocks_cover_all_close_points() {
        let pts = random_points(1500, 4);
        let grid = PointGrid::new(&pts, 0.04).unwrap();
        for c in 0..grid.num_cells() {
            let found = block_members(&grid, c, 1);
            for s in grid.cell_slots(c) {
                let i = grid.slot_indices()[s] as usize;
                for j in 0..pts.len() {
                    if (pts[i] - pts[j]).norm() < 0.04 {
                        assert!(found.binary_search(&(j as u32)).is_ok());
                    }
                }
            }
        }
    }

    /// The brute-force answer of [`PointGrid::nearest_k`]: every point within `max_r` of `q`, by
    /// (squared distance, index), the first `k`.
    fn brute_nearest(pts: &[Point3], q: &Point3, k: usize, max_r: f64) -> Vec<(f64, usize)> {
        let mut all: Vec<(f64, usize)> = pts
            .iter()
            .enumerate()
            .filter(|(_, p)| is_finite_point(p))
            .map(|(i, p)| (dist2(&[p.x, p.y, p.z], q), i))
            .filter(|&(d2, _)| d2 <= max_r * max_r)
            .collect();
        all.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        all.truncate(k);
        all
    }

    /// A far point: none, one a few metres away (rows or hash lookup), or one so far that the
    /// frame is clamped and cells are shared.
    fn outlier() -> impl Strategy<Value = Option<[f64; 3]>> {
        prop_oneof![
            Just(None),
            prop::array::uniform3(-3.0f64..3.0).prop_map(Some),
            prop::array::uniform3(-2.0e4f64..2.0e4).prop_map(Some),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 48,
            rng_seed: proptest::test_runner::RngSeed::Fixed(18),
            failure_persistence: None,
            ..Default::default()
        })]

        /// The grid's queries (any lookup, exact or clamped frame, queries inside and outside the
        /// cloud) answer what a scan of all points answers, bit for bit.
        #[test]
        fn queries_match_brute_force(
            seed in any::<u64>(),
            n in 1usize..500,
            cell in 0.004f64..0.08,
            far in outlier(),
            k in 1usize..10,
            queries in prop::collection::vec((prop::array::uniform3(-0.7f64..0.7), 0.0f64..0.12), 6),
        ) {
            let mut pts = random_points(n, seed);
            pts.extend(far.map(Point3::from));
            pts.push(Point3::new(f64::NAN, 0.0, 0.0));
            let grid = PointGrid::new(&pts, cell).unwrap();
            let (mut ranges, mut knn) = (Vec::new(), Vec::new());
            // Queries at stored points too (distance 0, ties).
            let at_points = pts.iter().take(3).map(|p| ([p.x, p.y, p.z], 0.05));
            for (q, r) in queries.into_iter().chain(at_points) {
                let q = Point3::from(q);
                let brute_any = brute_nearest(&pts, &q, 1, r).len() == 1;
                prop_assert_eq!(grid.any_within(&q, r, &mut ranges), brute_any);
                for max_r in [r, f64::INFINITY] {
                    grid.nearest_k(&q, k, max_r, &mut knn);
                    prop_assert_eq!(&knn, &brute_nearest(&pts, &q, k, max_r));
                }
            }
        }

        /// The blocks of reach 1 and 2 hold exactly the points whose cells lie that close (in
        /// every axis) to the cell, and the sliding blocks equal the looked-up ones.
        #[test]
        fn blocks_hold_exactly_the_close_cells(
            seed in any::<u64>(),
            n in 1usize..400,
            cell in 0.004f64..0.08,
            far in prop::option::of(prop::array::uniform3(-3.0f64..3.0)),
        ) {
            let mut pts = random_points(n, seed);
            pts.extend(far.map(Point3::from));
            let grid = PointGrid::new(&pts, cell).unwrap();
            let coords = |p: &Point3| [p.x, p.y, p.z].map(|v| (v * (1.0 / cell)).floor() as i64);
            for c in (0..grid.num_cells()).step_by(7) {
                let centre = coords(&pts[grid.slot_indices()[grid.cell_slots(c).start] as usize]);
                for reach in [1, 2] {
                    let expected: Vec<u32> = (0..pts.len() as u32)
                        .filter(|&j| {
                            let q = coords(&pts[j as usize]);
                            (0..3).all(|a| (q[a] - centre[a]).abs() <= reach as i64)
                        })
                        .collect();
                    prop_assert_eq!(block_members(&grid, c, reach), expected);
                }
            }
            let mut expected = Vec::new();
            let mut ok = true;
            grid.for_each_block(0..grid.num_cells(), |c, got| {
                grid.cell_block(c, 1, &mut expected);
                ok &= got == &expected[..];
            });
            prop_assert!(ok);
        }
    }
}

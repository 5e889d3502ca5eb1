//! A uniform spatial grid over a point set: occupied cells only, points stored cell by cell.
//!
//! This is the neighbour search of the pre-processing stages. Building it is O(n) (an LSD radix
//! sort of the cell keys); queries look at the 3×3×3 block (or wider rings) of cells around the
//! query. The points of each cell lie contiguously, and the cells of one x-row of a block are
//! consecutive, so a block is nine contiguous slices ([`PointGrid::for_each_block`] walks them for
//! every cell in order). The grid keeps a single-precision structure-of-arrays copy of the
//! positions ([`PointGrid::slot_offsets`]); a cell's block is copied once into a
//! [`GatheredBlock`], which [`GatheredBlock::offsets_within`] and
//! [`GatheredBlock::distances_within`] scan eight lanes at a time (AVX2 when the CPU has it) and compact without branches,
//! for every point of the cell. For the clouds of a table scene (surfaces sampled every few
//! millimetres) this is several times faster than a k-d tree, and queries allocate nothing.
//!
//! Cells are cubes of side `cell_m` (metres, in the cloud's frame) aligned to the origin of that
//! frame: the cell of a point p is `floor(p / cell_m)` per axis. Non-finite points are not stored.
//! Cell coordinates are stored relative to the smallest occupied cell and clamped to 2²¹ − 1 per
//! axis; a cloud wider than that (2 million cells, e.g. 2 km at 1 mm cells) shares its outermost
//! cells between far points, which keeps every query exact (distances are always checked) but slower.
//!
//! The radix sort of the cell keys is written here because none of the allowed crates sorts
//! integer keys in O(n). The voxel filter needs the points grouped by cell but not the cells in
//! order: [`map_cell_groups`] groups them in parallel by hashed partitions, without a sort.

use crate::math::Point3;
use rayon::prelude::*;
use std::ops::Range;

/// Largest relative cell coordinate per axis (21 bits, so a linear key fits 63 bits).
const AXIS_MAX: i64 = (1 << 21) - 1;
/// Marker of an empty slot in the dense or hashed cell lookup.
const EMPTY: u32 = u32::MAX;
/// Points per parallel task of the neighbour loops over [`PointGrid::cell_chunks`] (enough work
/// to pay for a task, small enough to balance two to sixteen threads on a table scene).
pub const POINTS_PER_TASK: usize = 512;
/// Slots per parallel task of the gathers that build a grid.
const GATHER_PER_TASK: usize = 8192;
/// Most points a grid holds (indices are stored as `u32`); further points are ignored.
pub const MAX_POINTS: usize = (u32::MAX - 1) as usize;

/// True when all three coordinates are finite.
#[inline]
pub fn is_finite_point(p: &Point3) -> bool {
    p.x.is_finite() && p.y.is_finite() && p.z.is_finite()
}

/// `floor(t)` as an integer, saturating for huge values. Written out because `f64::floor` is a
/// library call on baseline x86-64 (no SSE4.1) and was the largest cost of building a grid.
#[inline]
fn floor_i64(t: f64) -> i64 {
    let i = t as i64;
    i.saturating_sub((t < i as f64) as i64)
}

/// Integer cell coordinates of a point (saturating for huge values).
#[inline]
fn cell_coords(p: &Point3, inv_cell: f64) -> [i64; 3] {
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
struct CellFrame {
    inv_cell: f64,
    base: [i64; 3],
    dims: [i64; 3],
    /// True when no axis had to be clamped (every occupied cell has its own key).
    exact: bool,
}

impl CellFrame {
    /// The frame of the finite points among the first [`MAX_POINTS`] of `points`, or `None` when
    /// there are none. (The bounding box is taken in floating point and only its corners are
    /// floored: `floor` is monotonic, so this equals the range of the points' cells.)
    fn of(points: &[Point3], inv_cell: f64) -> Option<CellFrame> {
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
    fn clamped(&self, p: &Point3) -> [i64; 3] {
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
    fn key_of_member(&self, p: &Point3) -> u64 {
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
    fn key(&self, r: [i64; 3]) -> u64 {
        ((r[2] * self.dims[1] + r[1]) * self.dims[0] + r[0]) as u64
    }

    /// Relative coordinates of a key.
    #[inline]
    fn decode(&self, key: u64) -> [i64; 3] {
        let k = key as i64;
        let x = k % self.dims[0];
        let yz = k / self.dims[0];
        [x, yz % self.dims[1], yz / self.dims[1]]
    }

    /// Number of bits needed for any key of this frame.
    fn key_bits(&self) -> u32 {
        let max_key = self.key([self.dims[0] - 1, self.dims[1] - 1, self.dims[2] - 1]);
        64 - max_key.leading_zeros()
    }
}

/// Finite points sorted by cell (ties in index order), in the most compact form available.
enum SortedCells {
    /// `key << shift | index`, sorted.
    Packed { values: Vec<u64>, shift: u32 },
    /// `(key, index)` pairs, sorted, when key and index bits do not fit one `u64`.
    Pairs(Vec<(u64, u32)>),
}

impl SortedCells {
    /// Sorts the finite points among the first [`MAX_POINTS`] by their (clamped) cell key.
    fn build(points: &[Point3], frame: &CellFrame) -> SortedCells {
        let n = points.len().min(MAX_POINTS);
        let index_bits = 64 - (n as u64).leading_zeros();
        let key_bits = frame.key_bits();
        if key_bits + index_bits <= 64 {
            // Keys in parallel (rayon keeps the order), in index order.
            // (An indexed map writes in place; non-finite points are marked and removed after.)
            let mut values: Vec<u64> = points[..n]
                .par_iter()
                .enumerate()
                .with_min_len(8192)
                .map(|(i, p)| {
                    if is_finite_point(p) {
                        (frame.key_of_member(p) << index_bits) | i as u64
                    } else {
                        u64::MAX
                    }
                })
                .collect();
            // No packed value is all ones: the index bits hold at most n - 1 < 2^index_bits - 1.
            values.retain(|&v| v != u64::MAX);
            // Values are built in index order and the sort is stable, so sorting the key bits
            // alone leaves equal keys in index order.
            radix_sort(&mut values, index_bits, key_bits);
            SortedCells::Packed {
                values,
                shift: index_bits,
            }
        } else {
            let mut pairs: Vec<(u64, u32)> = points[..n]
                .iter()
                .enumerate()
                .filter(|(_, p)| is_finite_point(p))
                .map(|(i, p)| (frame.key_of_member(p), i as u32))
                .collect();
            pairs.sort_unstable();
            SortedCells::Pairs(pairs)
        }
    }

    fn len(&self) -> usize {
        match self {
            SortedCells::Packed { values, .. } => values.len(),
            SortedCells::Pairs(p) => p.len(),
        }
    }

    /// (cell key, point index) of the i-th sorted entry.
    #[inline]
    fn get(&self, i: usize) -> (u64, u32) {
        match self {
            SortedCells::Packed { values, shift } => {
                let v = values[i];
                (v >> shift, (v & ((1u64 << shift) - 1)) as u32)
            }
            SortedCells::Pairs(p) => p[i],
        }
    }
}

/// Stable LSD radix sort of `values` by bits `lo_bit .. lo_bit + n_bits` (digits of at most 12
/// bits, as few passes as that allows; passes whose digit is the same for every value are skipped).
/// Large inputs are sorted by chunks in parallel on rayon's current pool ([`par_radix_sort`]); a
/// stable sort has one result, so it does not depend on the thread count.
pub(crate) fn radix_sort(values: &mut Vec<u64>, lo_bit: u32, n_bits: u32) {
    if values.len() >= 2 * RADIX_CHUNK && rayon::current_num_threads() > 1 {
        par_radix_sort(values, lo_bit, n_bits);
    } else {
        radix_sort_by_key(values, |&v| v >> lo_bit, n_bits);
    }
}

/// Values per parallel task of [`par_radix_sort`].
const RADIX_CHUNK: usize = 16_384;

/// [`radix_sort`] in parallel: per pass, each chunk of [`RADIX_CHUNK`] values counts its digits,
/// the counts give each chunk's place in every bucket (buckets in order, chunks in order within
/// a bucket, so equal digits keep their order), and the chunks scatter their values there side by
/// side.
fn par_radix_sort(values: &mut Vec<u64>, lo_bit: u32, n_bits: u32) {
    let n = values.len();
    if n < 2 || n_bits == 0 {
        return;
    }
    let passes = n_bits.div_ceil(12);
    let digit = n_bits.div_ceil(passes);
    let buckets = 1usize << digit;
    let mask = (buckets - 1) as u64;
    let mut tmp = vec![0u64; n];
    for p in 0..passes {
        let shift = lo_bit + p * digit;
        let bucket = |v: u64| ((v >> shift) & mask) as usize;
        let counts: Vec<Vec<u32>> = values
            .par_chunks(RADIX_CHUNK)
            .map(|chunk| {
                let mut h = vec![0u32; buckets];
                for &v in chunk {
                    h[bucket(v)] += 1;
                }
                h
            })
            .collect();
        // Where each chunk's values of each bucket go (buckets in order, chunks in order within
        // a bucket); a pass whose digit is the same for every value changes nothing: skipped.
        let mut starts = vec![vec![0u32; buckets]; counts.len()];
        let mut at = 0u32;
        let mut same_digit = false;
        for b in 0..buckets {
            let before = at;
            for (c, h) in counts.iter().enumerate() {
                starts[c][b] = at;
                at += h[b];
            }
            same_digit |= (at - before) as usize == n;
        }
        if same_digit {
            continue;
        }
        let target = SharedTarget(tmp.as_mut_ptr());
        let target = &target;
        values
            .par_chunks(RADIX_CHUNK)
            .zip(starts.into_par_iter())
            .for_each(|(chunk, mut next)| {
                for &v in chunk {
                    let slot = &mut next[bucket(v)];
                    let i = *slot as usize;
                    assert!(i < n, "radix sort: a place beyond the values");
                    // SAFETY: `i < n` (checked) and the places of all chunks and buckets are
                    // disjoint runs that together cover 0..n once (from the counts of these very
                    // values), so no two writes touch the same element of `tmp`, which is not
                    // otherwise used until the loop ends.
                    unsafe { *target.at(i) = v };
                    *slot += 1;
                }
            });
        std::mem::swap(values, &mut tmp);
    }
}

/// Stable LSD radix sort of `values` by the low `n_bits` bits of `key` (digits of at most 12
/// bits, as few passes as that allows; passes whose digit is the same for every value are skipped).
fn radix_sort_by_key<T: Copy + Default>(values: &mut Vec<T>, key: impl Fn(&T) -> u64, n_bits: u32) {
    if values.len() < 2 || n_bits == 0 {
        return;
    }
    let passes = n_bits.div_ceil(12);
    let digit = n_bits.div_ceil(passes);
    let buckets = 1usize << digit;
    let mask = (buckets - 1) as u64;
    let mut hist = vec![0u32; buckets * passes as usize];
    for v in values.iter() {
        let mut x = key(v);
        for h in hist.chunks_exact_mut(buckets) {
            h[(x & mask) as usize] += 1;
            x >>= digit;
        }
    }
    let mut tmp = vec![T::default(); values.len()];
    for (p, h) in hist.chunks_exact_mut(buckets).enumerate() {
        if h.iter().any(|&c| c as usize == values.len()) {
            continue;
        }
        let mut sum = 0u32;
        for c in h.iter_mut() {
            let count = *c;
            *c = sum;
            sum += count;
        }
        let shift = p as u32 * digit;
        for v in values.iter() {
            let b = ((key(v) >> shift) & mask) as usize;
            tmp[h[b] as usize] = *v;
            h[b] += 1;
        }
        std::mem::swap(values, &mut tmp);
    }
}

/// A finite point as [`map_cell_groups`] groups it: its cell's linear key, its index in the input,
/// and its position inside its cell in cell units (each coordinate in [0, 1], single precision:
/// 6e-8 of a cell, a fraction of a nanometre at millimetre cells). Moving the position along with
/// the key makes each cell's points contiguous in memory, so the per-cell work reads them in order
/// instead of gathering them from the input at random.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct CellMember {
    key: u32,
    /// Index of the point in the input slice.
    pub index: u32,
    /// Position inside the cell, cell units, per axis in [0, 1].
    pub in_cell: [f32; 3],
}

/// Points per parallel task of the passes over a whole input: [`map_cell_groups`]'s records and
/// the cell frame's bounds.
const RECORDS_PER_TASK: usize = 16_384;

/// Records per partition of [`map_cell_groups`] on average (a partition's cell table, about twice
/// as many entries of eight bytes, then fits the first-level cache).
const RECORDS_PER_PARTITION: usize = 1024;

/// Calls `choose(members)` for every cell of side `cell_m` that holds finite points, with the
/// cell's [`CellMember`]s in ascending index, and returns the results: in an order fixed by the
/// input (not by the thread count) but not sorted by cell. `None` when `cell_m` is not a positive
/// finite number, no point is finite, or the cloud is too wide for 31-bit cell keys (use
/// [`for_each_cell_group`] then).
///
/// Grouping without sorting, in parallel throughout: chunks of the input compute their records
/// and bin them by a hash of the cell key into partitions (a counting sort inside the chunk, so
/// each chunk's records of one partition are contiguous and in index order); then every partition
/// gathers its records from the chunks in chunk order and groups them by cell with a small
/// open-addressing table, stably, so each cell's members come out in index order. Every cell lies
/// in exactly one partition. (The radix sort of all records this replaces ran on one thread and
/// was the largest serial part of the planner on two cores.)
pub(crate) fn map_cell_groups<R: Send>(
    points: &[Point3],
    cell_m: f64,
    choose: impl Fn(&[CellMember]) -> R + Sync,
) -> Option<Vec<R>> {
    if !(cell_m.is_finite() && cell_m > 0.0) {
        return None;
    }
    let frame = CellFrame::of(points, 1.0 / cell_m)?;
    if !frame.exact || frame.key_bits() > 31 {
        return None;
    }
    let n = points.len().min(MAX_POINTS);
    let partition_bits = (n / RECORDS_PER_PARTITION)
        .max(1)
        .next_power_of_two()
        .trailing_zeros()
        .min(12);
    let n_partitions = 1usize << partition_bits;
    // Per chunk: its records ordered by partition, and where each partition's run starts.
    let chunks: Vec<(Vec<CellMember>, Vec<u32>)> = points[..n]
        .par_chunks(RECORDS_PER_TASK)
        .enumerate()
        .map(|(c, chunk)| binned_records(&frame, chunk, c * RECORDS_PER_TASK, partition_bits))
        .collect();
    let results: Vec<Vec<R>> = (0..n_partitions)
        .into_par_iter()
        .map_init(PartitionScratch::default, |scratch, part| {
            let runs = chunks
                .iter()
                .map(|(records, starts)| &records[starts[part] as usize..starts[part + 1] as usize]);
            scratch.group(runs, &choose)
        })
        .collect();
    Some(results.into_iter().flatten().collect())
}

/// The partition of a cell key among `1 << partition_bits` (the product's high bits).
#[inline(always)]
fn partition_of(key: u32, partition_bits: u32) -> usize {
    if partition_bits == 0 {
        0
    } else {
        (key.wrapping_mul(0x9E37_79B1) >> (32 - partition_bits)) as usize
    }
}

with_wide_vectors!(
    /// The records of the finite points of one chunk of [`map_cell_groups`]' input (`base`: the
    /// index of its first point), ordered by partition (a counting sort, so in index order within
    /// each), and where each partition's run starts (`1 << partition_bits` + 1 entries).
    fn binned_records(
        frame: &CellFrame,
        chunk: &[Point3],
        base: usize,
        partition_bits: u32,
    ) -> (Vec<CellMember>, Vec<u32>) => binned_records_kernel
);

#[inline(always)]
fn binned_records_kernel(
    frame: &CellFrame,
    chunk: &[Point3],
    base: usize,
    partition_bits: u32,
) -> (Vec<CellMember>, Vec<u32>) {
    let n_partitions = 1usize << partition_bits;
    let mut records = Vec::with_capacity(chunk.len());
    let mut counts = vec![0u32; n_partitions + 1];
    for (i, p) in chunk.iter().enumerate() {
        if !is_finite_point(p) {
            continue;
        }
        // As CellFrame::key_and_position_of_member, with f64::floor instead of floor_i64: one
        // instruction in the AVX2 build (which has SSE4.1's rounding), the same cells and
        // positions (the floor of a finite value inside the frame is exact either way).
        let t = [p.x * frame.inv_cell, p.y * frame.inv_cell, p.z * frame.inv_cell];
        let c = t.map(f64::floor);
        let key = frame.key([0, 1, 2].map(|a| c[a] as i64 - frame.base[a])) as u32;
        let in_cell = [0, 1, 2].map(|a| (t[a] - c[a]) as f32);
        counts[partition_of(key, partition_bits) + 1] += 1;
        records.push(CellMember {
            key,
            index: (base + i) as u32,
            in_cell,
        });
    }
    for j in 1..=n_partitions {
        counts[j] += counts[j - 1];
    }
    let starts = counts.clone();
    let mut binned = vec![CellMember::default(); records.len()];
    for m in records {
        let at = &mut counts[partition_of(m.key, partition_bits)];
        binned[*at as usize] = m;
        *at += 1;
    }
    (binned, starts)
}

/// Scratch buffers of one task of [`map_cell_groups`], reused across its partitions.
#[derive(Default)]
struct PartitionScratch {
    /// Open addressing, `(key, cell)`; `cell == EMPTY` marks a free entry.
    table: Vec<(u32, u32)>,
    /// Cell of each record, in record order.
    cell_of_record: Vec<u32>,
    /// Records per cell, then where each cell's run starts in `grouped`.
    counts: Vec<u32>,
    grouped: Vec<CellMember>,
}

impl PartitionScratch {
    /// Groups the records of one partition (`runs`, concatenated, in index order) by cell and
    /// returns `choose` of each cell, cells in the order of their first record.
    fn group<'a, R>(
        &mut self,
        runs: impl Iterator<Item = &'a [CellMember]> + Clone,
        choose: &impl Fn(&[CellMember]) -> R,
    ) -> Vec<R> {
        let total: usize = runs.clone().map(<[CellMember]>::len).sum();
        if total == 0 {
            return Vec::new();
        }
        let size = (2 * total).next_power_of_two().max(16);
        let mask = size - 1;
        // Multiplicative hashing (the high bits of the product), with a multiplier other than the
        // partition's, so the keys of one partition spread over the table.
        let shift = 32u32.saturating_sub(size.trailing_zeros());
        self.table.clear();
        self.table.resize(size, (0, EMPTY));
        self.cell_of_record.clear();
        self.counts.clear();
        for m in runs.clone().flatten() {
            let mut h = (m.key.wrapping_mul(0x85EB_CA6B) >> shift) as usize;
            let cell = loop {
                let (k, c) = self.table[h];
                if c == EMPTY {
                    let c = self.counts.len() as u32;
                    self.table[h] = (m.key, c);
                    self.counts.push(0);
                    break c;
                }
                if k == m.key {
                    break c;
                }
                h = (h + 1) & mask;
            };
            self.counts[cell as usize] += 1;
            self.cell_of_record.push(cell);
        }
        let mut start = 0u32;
        for c in self.counts.iter_mut() {
            let count = *c;
            *c = start;
            start += count;
        }
        self.grouped.clear();
        self.grouped.resize(total, CellMember::default());
        for (m, &cell) in runs.flatten().zip(&self.cell_of_record) {
            let at = &mut self.counts[cell as usize];
            self.grouped[*at as usize] = *m;
            *at += 1;
        }
        // counts[c] now holds the end of cell c's run.
        let mut out = Vec::with_capacity(self.counts.len());
        let mut begin = 0usize;
        for &end in &self.counts {
            out.push(choose(&self.grouped[begin..end as usize]));
            begin = end as usize;
        }
        out
    }
}

/// Calls `f` with the indices of each group of finite points that share a cell of side `cell_m`
/// (exact cells: no clamping), groups in cell-key order, indices ascending within a group.
/// Does nothing when `cell_m` is not a positive finite number or no point is finite.
pub(crate) fn for_each_cell_group(points: &[Point3], cell_m: f64, mut f: impl FnMut(&[u32])) {
    if !(cell_m.is_finite() && cell_m > 0.0) {
        return;
    }
    let Some(frame) = CellFrame::of(points, 1.0 / cell_m) else {
        return;
    };
    let mut group: Vec<u32> = Vec::with_capacity(64);
    if frame.exact {
        match SortedCells::build(points, &frame) {
            SortedCells::Packed { values, shift } => {
                let mask = (1u64 << shift) - 1;
                let mut current = u64::MAX;
                for v in values {
                    let key = v >> shift;
                    if key != current && !group.is_empty() {
                        f(&group);
                        group.clear();
                    }
                    current = key;
                    group.push((v & mask) as u32);
                }
            }
            SortedCells::Pairs(pairs) => {
                let mut current = u64::MAX;
                for (key, idx) in pairs {
                    if key != current && !group.is_empty() {
                        f(&group);
                        group.clear();
                    }
                    current = key;
                    group.push(idx);
                }
            }
        }
    } else {
        // A cloud wider than 2^21 cells: sort by the full cell coordinates instead.
        let n = points.len().min(MAX_POINTS);
        let mut entries: Vec<([i64; 3], u32)> = points[..n]
            .iter()
            .enumerate()
            .filter(|(_, p)| is_finite_point(p))
            .map(|(i, p)| {
                let c = cell_coords(p, frame.inv_cell);
                ([c[2], c[1], c[0]], i as u32)
            })
            .collect();
        entries.sort_unstable();
        let mut current = None;
        for (key, idx) in entries {
            if current != Some(key) && !group.is_empty() {
                f(&group);
                group.clear();
            }
            current = Some(key);
            group.push(idx);
        }
    }
    if !group.is_empty() {
        f(&group);
    }
}

/// How occupied cells are found from their key.
#[derive(Debug, Clone)]
enum Lookup {
    /// One entry per possible key (used when the frame is small).
    Dense(Vec<u32>),
    /// Per x-row of the frame (index `z * dims[1] + y`), the first occupied cell of that row or a
    /// later one: the occupied cells of row `r` are `starts[r]..starts[r + 1]`, ascending in x
    /// (used when the frame has too many cells for `Dense` but not too many rows).
    Rows(Vec<u32>),
    /// Open addressing with linear probing, `(key, cell)`; `cell == EMPTY` marks a free slot.
    Hash { table: Vec<(u64, u32)>, shift: u32 },
}

/// `out`'s elements for writes from several tasks at distinct places (see
/// [`PointGrid::scatter_to_input`]).
struct SharedTarget<T>(*mut T);

// SAFETY: only used to write distinct elements of one `&mut [T]` from several threads, which is
// sound for `T: Send` (each element is handed to exactly one thread).
unsafe impl<T: Send> Sync for SharedTarget<T> {}

impl<T> SharedTarget<T> {
    /// Pointer to element `i` (a method, so closures capture the whole wrapper, not its field).
    #[inline]
    fn at(&self, i: usize) -> *mut T {
        // SAFETY: callers pass an index within the slice (checked by `scatter_to_input`).
        unsafe { self.0.add(i) }
    }
}

/// A uniform grid over the finite points of a slice (see the module docs).
#[derive(Debug, Clone)]
pub struct PointGrid {
    frame: Option<CellFrame>,
    cell_m: f64,
    cell_keys: Vec<u64>,
    cell_start: Vec<u32>,
    /// Length of the input slice (every slot index is below it).
    input_len: usize,
    slot_index: Vec<u32>,
    slot_pos: Vec<[f64; 3]>,
    origin: [f64; 3],
    sx: Vec<f32>,
    sy: Vec<f32>,
    sz: Vec<f32>,
    lookup: Lookup,
}

impl PointGrid {
    /// Builds a grid of cubic cells of side `cell_m` metres over the finite points of `points`
    /// (at most [`MAX_POINTS`] of them). Returns `None` when `cell_m` is not a positive finite number.
    /// An input without finite points gives an empty grid.
    pub fn new(points: &[Point3], cell_m: f64) -> Option<PointGrid> {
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
    pub fn with_occupancy(points: &[Point3], target_per_cell: f64) -> Option<PointGrid> {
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
    pub fn cell_m(&self) -> f64 {
        self.cell_m
    }

    /// Number of points stored (the finite ones).
    pub fn len(&self) -> usize {
        self.slot_index.len()
    }

    /// True when no point is stored.
    pub fn is_empty(&self) -> bool {
        self.slot_index.is_empty()
    }

    /// The largest extent of the occupied cells along any axis, in cells (0 when empty): a ring
    /// search around any occupied cell has visited every point once its ring reaches this.
    pub fn span_cells(&self) -> usize {
        self.frame
            .map_or(0, |f| f.dims.iter().copied().max().unwrap_or(1) as usize)
    }

    /// Number of occupied cells.
    pub fn num_cells(&self) -> usize {
        self.cell_keys.len()
    }

    /// The slots (positions in [`Self::slot_positions`]) of the points of occupied cell `cell`
    /// (`cell < num_cells()`).
    pub fn cell_slots(&self, cell: usize) -> Range<usize> {
        self.cell_start[cell] as usize..self.cell_start[cell + 1] as usize
    }

    /// [`Self::cell_chunks`] with each chunk's part of `per_slot` (a slice with one entry per slot,
    /// `len()` long): `(cells, first slot, the chunk's slots of per_slot)`, in cell order, so that
    /// parallel tasks each fill their own slots and the whole is in slot order.
    ///
    /// # Panics
    /// When `per_slot` is shorter than the grid.
    pub fn chunk_parts<'a, T>(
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
    pub fn cell_chunks(&self, points_per_chunk: usize) -> Vec<Range<usize>> {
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

    /// The radius around `q` (an offset as from [`Self::offset_of`], metres) inside which every
    /// stored point lies in the 3×3×3 block of q's cell: one cell plus q's distance to the nearest
    /// face of its own cell, less 1 µm for the single-precision offsets. One cell when cells are
    /// shared (a cloud wider than the key range), where the faces are not known.
    #[inline]
    pub fn block_radius(&self, q: [f32; 3]) -> f64 {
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

    /// Point positions in slot order (cell by cell), metres.
    pub fn slot_positions(&self) -> &[[f64; 3]] {
        &self.slot_pos
    }

    /// Index into the input slice of the point in each slot.
    pub fn slot_indices(&self) -> &[u32] {
        &self.slot_index
    }

    /// Writes `value(s)` to `out[slot_indices()[s]]` for every slot `s`, chunks of slots in
    /// parallel (each input point has at most one slot, so the writes never meet); the other
    /// entries of `out` are left as they are.
    ///
    /// # Panics
    /// When `out` is shorter than the input the grid was built on.
    pub fn scatter_to_input<T: Send>(&self, out: &mut [T], value: impl Fn(usize) -> T + Sync) {
        assert!(
            out.len() >= self.input_len,
            "scatter_to_input: `out` holds {} values, the grid's input {}",
            out.len(),
            self.input_len
        );
        let target = SharedTarget(out.as_mut_ptr());
        let target = &target;
        self.slot_index
            .par_chunks(GATHER_PER_TASK)
            .enumerate()
            .for_each(|(chunk, indices)| {
                let first = chunk * GATHER_PER_TASK;
                for (k, &i) in indices.iter().enumerate() {
                    // SAFETY: every index is below the input's length, so below `out.len()`
                    // (checked above), and the slot
                    // indices are distinct (each finite input point is put in exactly one slot
                    // when the grid is built, and they never change), so no two writes, in this
                    // task or another, touch the same element while `out` is borrowed mutably.
                    // The old value is dropped in place, as an assignment would.
                    unsafe { *target.at(i as usize) = value(first + k) };
                }
            });
    }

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
    pub fn for_each_block(&self, cells: Range<usize>, mut f: impl FnMut(usize, &[Range<usize>])) {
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
    pub fn cell_block(&self, cell: usize, reach: usize, out: &mut Vec<Range<usize>>) {
        out.clear();
        if let Some(frame) = &self.frame {
            let r = frame.decode(self.cell_keys[cell]);
            self.block_at(frame, r, reach.min(AXIS_MAX as usize) as i64, out);
        }
    }

    /// Clears `out` and fills it with the indices (into the input slice) of the points within
    /// `radius_m` (inclusive) of `query`, in slot order. A non-finite query or radius finds nothing.
    pub fn radius_neighbours(&self, query: &Point3, radius_m: f64, out: &mut Vec<usize>) {
        out.clear();
        let Some(frame) = &self.frame else {
            return;
        };
        if !(is_finite_point(query) && radius_m.is_finite() && radius_m >= 0.0) {
            return;
        }
        let reach = (radius_m / self.cell_m).ceil().min(AXIS_MAX as f64) as i64;
        let mut ranges = Vec::new();
        // Clamping is a contraction, so every point within the radius is within `reach` cells of
        // the clamped query (points beyond the frame's edge were clamped the same way).
        self.block_at(frame, frame.clamped(query), reach, &mut ranges);
        let r2 = radius_m * radius_m;
        for range in ranges {
            for s in range {
                if dist2(&self.slot_pos[s], query) <= r2 {
                    out.push(self.slot_index[s] as usize);
                }
            }
        }
    }

    /// True when some stored point lies within `radius_m` metres of `query` (boundary included);
    /// false for a non-finite query or radius. Stops at the first such point; `ranges` is scratch
    /// space for the cells' slot ranges, so repeated queries allocate nothing.
    pub fn any_within(&self, query: &Point3, radius_m: f64, ranges: &mut Vec<Range<usize>>) -> bool {
        let Some(frame) = &self.frame else {
            return false;
        };
        if !(is_finite_point(query) && radius_m.is_finite() && radius_m >= 0.0) {
            return false;
        }
        let reach = (radius_m / self.cell_m).ceil().min(AXIS_MAX as f64) as i64;
        // As in radius_neighbours: clamping keeps every point within the radius within reach.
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
    pub fn nearest_k(&self, query: &Point3, k: usize, max_radius_m: f64, out: &mut Vec<(f64, usize)>) {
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

impl PointGrid {
    /// Offset of a position from [`Self::origin`], single precision (the frame of
    /// [`Self::slot_offsets`]).
    #[inline]
    pub fn offset_of(&self, p: &[f64; 3]) -> [f32; 3] {
        let o = self.origin;
        [(p[0] - o[0]) as f32, (p[1] - o[1]) as f32, (p[2] - o[2]) as f32]
    }

    /// Origin of the single-precision offsets (the lower corner of the occupied cells), metres.
    pub fn origin(&self) -> [f64; 3] {
        self.origin
    }

    /// Point positions in slot order as single-precision offsets from [`Self::origin`]
    /// (structure of arrays: x, y, z), for vectorised distance loops. Offsets within a metre of
    /// the origin are exact to about 0.1 µm.
    pub fn slot_offsets(&self) -> (&[f32], &[f32], &[f32]) {
        let n = self.len();
        (&self.sx[..n], &self.sy[..n], &self.sz[..n])
    }

    /// Total number of slots in `ranges`.
    pub fn range_len(ranges: &[Range<usize>]) -> usize {
        ranges.iter().map(|r| r.len()).sum()
    }
}

/// Output of [`GatheredBlock::offsets_within`]: offsets (metres) and squared distances (m²) in
/// structure-of-arrays form; only the first `count` entries (its return value) are meaningful.
#[derive(Debug, Clone, Default)]
pub struct OffsetsWithin {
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
pub struct GatheredBlock {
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
const FAR_AWAY: f32 = 1.0e15;

/// Width of the chunks in which the block scans run (eight `f32` lanes: one AVX register, two SSE
/// ones); a gathered block is padded to a multiple of it.
pub const BLOCK_LANES: usize = 8;

/// One chunk of a block scan: a value per lane.
pub type Lanes = [f32; BLOCK_LANES];

/// Defines `$name`, which runs `$kernel` (an `#[inline(always)]` function of the same arguments)
/// compiled for AVX2 when the CPU has it (x86-64; std detects it once and caches the answer) and
/// for the build's baseline otherwise. The kernels are plain loops over [`Lanes`] that the
/// compiler vectorises: eight lanes in one register with AVX2, in two without. The arithmetic is
/// the same either way (no fused multiply-add is introduced), so results do not depend on the CPU.
macro_rules! with_wide_vectors {
    ($(#[$meta:meta])* $vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) -> $ret:ty => $kernel:path) => {
        $(#[$meta])*
        $vis fn $name($($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx2")]
                fn wide($($arg: $ty),*) -> $ret {
                    $kernel($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: `wide` only needs AVX2, which the CPU was just found to have.
                    return unsafe { wide($($arg),*) };
                }
            }
            $kernel($($arg),*)
        }
    };
}
pub(crate) use with_wide_vectors;

impl GatheredBlock {
    /// Number of gathered points (padding excluded).
    pub fn len(&self) -> usize {
        self.n
    }

    /// True when nothing was gathered.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The gathered points [`BLOCK_LANES`] at a time as offsets from `q` (an offset as from
    /// [`PointGrid::offset_of`]): `[dx, dy, dz, d²]` in metres and m², single precision. The
    /// padding lies far away (finite, beyond any bound). The one distance loop of the three scans
    /// over a block (these two and the smoothing's one-pass moments).
    #[inline(always)]
    pub fn lane_chunks(&self, q: [f32; 3]) -> impl Iterator<Item = [Lanes; 4]> + '_ {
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
    pub fn offsets_within(&self, q: [f32; 3], bound2: f32, out: &mut OffsetsWithin) -> usize {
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
    pub fn distances_within(&self, q: [f32; 3], bound2: f32, out: &mut Vec<f32>) -> usize {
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
    /// place (overwritten by it) or into the padding (overwritten with [`FAR_AWAY`]). The grid's
    /// coordinate arrays carry [`BLOCK_LANES`] spare entries at their end for the source side.
    /// A call of `copy_from_slice` per range and axis, as before, spent more time in the calls
    /// than in the copying.
    pub fn gather(&self, ranges: &[Range<usize>], block: &mut GatheredBlock) {
        let n = Self::range_len(ranges);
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

/// Keeps `best` sorted ascending with at most `k` entries after offering `cand`.
#[inline]
pub(crate) fn insert_best(best: &mut Vec<(f64, usize)>, k: usize, cand: (f64, usize)) {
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

/// Squared distance between a stored position and a point.
#[inline]
pub(crate) fn dist2(a: &[f64; 3], b: &Point3) -> f64 {
    let dx = a[0] - b.x;
    let dy = a[1] - b.y;
    let dz = a[2] - b.z;
    dx * dx + dy * dy + dz * dz
}

#[inline]
fn hash_slot(key: u64, shift: u32) -> usize {
    (key.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> shift) as usize
}

fn build_lookup(frame: &CellFrame, cell_keys: &[u64], n_points: usize) -> Lookup {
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

    fn random_points(n: usize, seed: u64) -> Vec<Point3> {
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
    fn mapped_cell_groups_are_the_sorted_groups_whatever_the_threads() {
        // Non-finite points, a dense cloud (many points per cell, many partitions) and a sparse
        // one (one partition), cells far from the origin.
        let mut dense = random_points(30_000, 21);
        dense[17] = Point3::new(f64::NAN, 0.0, 0.0);
        dense[29_000] = Point3::new(0.0, f64::INFINITY, 0.0);
        let sparse: Vec<Point3> = random_points(300, 22)
            .into_iter()
            .map(|p| p + nalgebra::Vector3::new(-3.7, 12.1, 0.4))
            .collect();
        for (cloud, cell) in [(&dense, 0.01), (&dense, 0.003), (&sparse, 0.05)] {
            let mut expected = Vec::new();
            for_each_cell_group(cloud, cell, |g| expected.push(g.to_vec()));
            let indices = |g: &[CellMember]| g.iter().map(|m| m.index).collect::<Vec<u32>>();
            let runs: Vec<Vec<Vec<u32>>> = [1, 2, 5]
                .iter()
                .map(|&t| {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap();
                    pool.install(|| map_cell_groups(cloud, cell, indices).unwrap())
                })
                .collect();
            assert!(
                runs.iter().all(|r| *r == runs[0]),
                "order depends on the thread count"
            );
            let mut got = runs[0].clone();
            // Each group in ascending index; groups as sets equal the sorted ones.
            assert!(got.iter().all(|g| g.windows(2).all(|w| w[0] < w[1])));
            got.sort();
            expected.sort();
            assert_eq!(got, expected, "cell {cell}");
            // Positions inside the cell are within the cell.
            map_cell_groups(cloud, cell, |g| {
                assert!(
                    g.iter()
                        .all(|m| m.in_cell.iter().all(|&v| (0.0..=1.0).contains(&v)))
                )
            });
        }
        assert!(map_cell_groups(&[Point3::new(f64::NAN, 0.0, 0.0)], 0.01, |g| g.len()).is_none());
        assert!(map_cell_groups(&dense, 0.0, |g| g.len()).is_none());
    }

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
    fn radix_sort_sorts_and_is_stable() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut v: Vec<u64> = (0..5000u64)
            .map(|i| (rng.random_range(0..40_000u64) << 13) | i)
            .collect();
        let mut expected = v.clone();
        expected.sort_by_key(|x| (x >> 13, x & 0x1fff));
        radix_sort(&mut v, 13, 16);
        assert_eq!(v, expected);
    }

    #[test]
    fn parallel_radix_sort_equals_the_serial_one() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        // Key widths of one and two passes, one with a constant high digit (a skipped pass), and
        // lengths around the chunk size; the low 20 bits tell equal keys apart (stability).
        for (n, key_bits, key_range) in [
            (100_000usize, 20u32, 1u64 << 20),
            (2 * RADIX_CHUNK + 1, 12, 4096),
            (70_001, 24, 3000),
            (40_000, 31, 1 << 31),
        ] {
            let values: Vec<u64> = (0..n as u64)
                .map(|i| (rng.random_range(0..key_range) << 20) | i)
                .collect();
            let mut serial = values.clone();
            radix_sort_by_key(&mut serial, |&v| v >> 20, key_bits);
            let mut expected = values.clone();
            expected.sort_by_key(|&v| v >> 20);
            assert_eq!(serial, expected, "serial, {n} values, {key_bits} bits");
            for threads in [2, 3] {
                let mut parallel = values.clone();
                rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap()
                    .install(|| radix_sort(&mut parallel, 20, key_bits));
                assert_eq!(
                    parallel, expected,
                    "{threads} threads, {n} values, {key_bits} bits"
                );
            }
        }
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
    fn radius_query_matches_brute_force() {
        let pts = random_points(3000, 1);
        let grid = PointGrid::new(&pts, 0.03).unwrap();
        let mut out = Vec::new();
        for q in pts.iter().step_by(97) {
            grid.radius_neighbours(q, 0.05, &mut out);
            out.sort_unstable();
            let brute: Vec<usize> = (0..pts.len()).filter(|&i| (pts[i] - q).norm() <= 0.05).collect();
            assert_eq!(out, brute);
        }
    }

    #[test]
    fn any_within_matches_the_radius_query() {
        let pts = random_points(2000, 5);
        let grid = PointGrid::new(&pts, 0.02).unwrap();
        let (mut out, mut ranges) = (Vec::new(), Vec::new());
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        for _ in 0..500 {
            let q = Point3::new(
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.6..0.6),
                rng.random_range(-0.1..0.2),
            );
            let r = rng.random_range(0.0..0.05);
            grid.radius_neighbours(&q, r, &mut out);
            assert_eq!(grid.any_within(&q, r, &mut ranges), !out.is_empty(), "{q:?} {r}");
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
            assert_eq!(block.len(), PointGrid::range_len(&ranges));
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
        let mut out = Vec::new();
        grid.radius_neighbours(&Point3::origin(), 0.01, &mut out);
        out.sort_unstable();
        assert_eq!(out, vec![0, 3]);
        let mut knn = Vec::new();
        grid.nearest_k(&Point3::origin(), 3, 1.0, &mut knn);
        assert_eq!(knn.iter().map(|e| e.1).collect::<Vec<_>>(), vec![0, 3]);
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
}

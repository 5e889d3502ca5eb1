//! Points grouped by cell: [`map_cell_groups`] in parallel by hashed partitions, without
//! sorting (the voxel filter's grouping), and [`for_each_cell_group`] in cell-key order from the
//! radix sort.

use super::frame::{CellFrame, RECORDS_PER_TASK, cell_coords};
use super::sort::SortedCells;
use super::{EMPTY, MAX_POINTS, is_finite_point, with_wide_vectors};
use crate::math::Point3;
use rayon::prelude::*;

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
/// in exactly one partition. No step runs on one thread: a sort of all records would, and it
/// would be the largest serial part of a plan on two cores (docs/performance.md, appendix,
/// 2026-12-13).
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cloud::grid::tests::random_points;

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

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 32,
            rng_seed: proptest::test_runner::RngSeed::Fixed(18),
            failure_persistence: None,
            ..Default::default()
        })]

        /// The hashed grouping finds the same groups as the sorted one, each in index order,
        /// for any cloud size and cell size.
        #[test]
        fn hashed_groups_equal_sorted_groups(
            seed in proptest::prelude::any::<u64>(),
            n in 1usize..5000,
            cell in 0.002f64..0.3,
        ) {
            let pts = random_points(n, seed);
            let mut expected = Vec::new();
            for_each_cell_group(&pts, cell, |g| expected.push(g.to_vec()));
            let mut got = map_cell_groups(&pts, cell, |g| g.iter().map(|m| m.index).collect::<Vec<u32>>())
                .unwrap();
            proptest::prop_assert!(got.iter().all(|g| g.windows(2).all(|w| w[0] < w[1])));
            got.sort();
            expected.sort();
            proptest::prop_assert_eq!(got, expected);
        }
    }
}

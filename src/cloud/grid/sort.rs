//! The cell-key radix sorts: a serial LSD sort by key, the same in parallel by chunks (its
//! scatter writes through [`super::raw::RunWriter`]), and the finite points of a cloud sorted by
//! cell ([`SortedCells`]), which the grid is built from.

use super::frame::CellFrame;
use super::raw::run_writers;
use super::{MAX_POINTS, is_finite_point};
use crate::math::Point3;
use rayon::prelude::*;

/// Finite points sorted by cell (ties in index order), in the most compact form available.
pub(super) enum SortedCells {
    /// `key << shift | index`, sorted.
    Packed { values: Vec<u64>, shift: u32 },
    /// `(key, index)` pairs, sorted, when key and index bits do not fit one `u64`.
    Pairs(Vec<(u64, u32)>),
}

impl SortedCells {
    /// Sorts the finite points among the first [`MAX_POINTS`] by their (clamped) cell key.
    pub(super) fn build(points: &[Point3], frame: &CellFrame) -> SortedCells {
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

    pub(super) fn len(&self) -> usize {
        match self {
            SortedCells::Packed { values, .. } => values.len(),
            SortedCells::Pairs(p) => p.len(),
        }
    }

    /// (cell key, point index) of the i-th sorted entry.
    #[inline]
    pub(super) fn get(&self, i: usize) -> (u64, u32) {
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
        // A pass whose digit is the same for every value changes nothing: skipped.
        let same_digit = (0..buckets).any(|b| counts.iter().map(|h| h[b] as usize).sum::<usize>() == n);
        if same_digit {
            continue;
        }
        // Each chunk's values of each bucket go to its own run of `tmp` (buckets in order, chunks
        // in order within a bucket, so equal digits keep their order).
        let writers = run_writers(&mut tmp, &counts);
        values
            .par_chunks(RADIX_CHUNK)
            .zip(writers)
            .for_each(|(chunk, mut runs)| {
                for &v in chunk {
                    runs.push(bucket(v), v);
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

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

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig {
            cases: 32,
            rng_seed: proptest::test_runner::RngSeed::Fixed(18),
            failure_persistence: None,
            ..Default::default()
        })]

        /// Both radix sorts equal the standard library's stable sort by the key bits, for any key
        /// width and position, on one thread or several, below and above the parallel threshold.
        #[test]
        fn radix_sort_equals_the_std_stable_sort(
            seed in proptest::prelude::any::<u64>(),
            n in 0usize..3000,
            big in proptest::prelude::any::<bool>(),
            lo_bit in 0u32..24,
            n_bits in 0u32..40,
            threads in 1usize..4,
        ) {
            let n = if big { 2 * RADIX_CHUNK + 7 * n } else { n };
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            // Few distinct keys for short keys (many ties), the low bits arbitrary.
            let keys = 1u64 << n_bits;
            let values: Vec<u64> = (0..n)
                .map(|_| (rng.random_range(0..keys) << lo_bit) | (rng.random::<u64>() & ((1 << lo_bit) - 1)))
                .collect();
            let mut expected = values.clone();
            expected.sort_by_key(|&v| v >> lo_bit);
            let mut got = values.clone();
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| radix_sort(&mut got, lo_bit, n_bits));
            proptest::prop_assert_eq!(&got, &expected);
            let mut serial = values;
            radix_sort_by_key(&mut serial, |&v| v >> lo_bit, n_bits);
            proptest::prop_assert_eq!(serial, expected);
        }
    }
}

//! All of the grid's unsafe code, behind safe functions that check what they rely on.
//!
//! Three things need it:
//! - [`RunWriter`]: the parallel radix sort's scatter. Every task writes its values into its own
//!   runs of one output slice (one run per bucket); the runs are laid out here, end to end, so they
//!   are disjoint, and every write is checked against its run's end. No call, however wrong its
//!   counts or buckets, can write outside its own runs: a bad one panics.
//! - [`scatter_distinct`]: the grid's parallel write of per-slot values to input order. It checks
//!   that the indices are in bounds and distinct before writing anything.
//! - [`with_wide_vectors`]: runs a kernel compiled for AVX2 only after the CPU was found to have
//!   it. The kernels themselves are safe code (the `lanes` and `group` modules, the smoothing);
//!   only the call of their AVX2 copy is unsafe, and it is written once, here, in the macro.
//!
//! Nothing else of the grid uses `unsafe`.

use rayon::prelude::*;
use std::marker::PhantomData;

/// A mutable slice as a raw pointer, for writes from several tasks at places that this module
/// has made sure are distinct. Private to this module: only its functions create and use it.
struct SharedSlice<'a, T> {
    ptr: *mut T,
    len: usize,
    /// The slice stays mutably borrowed while this lives: nothing outside writes or reads it.
    _borrow: PhantomData<&'a mut [T]>,
}

// SAFETY: a `SharedSlice` is the exclusive borrow of a `[T]`; sharing it between threads only
// lets them write (move `T`s in, drop the old ones) at the places this module gives each of them,
// which are distinct (see `write`). Moving and dropping `T`s on other threads needs `T: Send`, as
// `par_iter_mut` does.
unsafe impl<T: Send> Sync for SharedSlice<'_, T> {}
// SAFETY: as for `Sync`: the pointer is an exclusive borrow of `[T]`, and `T: Send`.
unsafe impl<T: Send> Send for SharedSlice<'_, T> {}

impl<'a, T> SharedSlice<'a, T> {
    fn new(out: &'a mut [T]) -> Self {
        SharedSlice {
            ptr: out.as_mut_ptr(),
            len: out.len(),
            _borrow: PhantomData,
        }
    }

    /// Writes `value` at `i`, dropping the value there before (as an assignment does).
    ///
    /// # Safety
    /// `i < self.len`, and no other write or read of element `i` happens at the same time (from
    /// this thread or another) while the slice is shared.
    #[inline(always)]
    unsafe fn write(&self, i: usize, value: T) {
        debug_assert!(i < self.len, "write at {i} of {}", self.len);
        // SAFETY: `i < self.len` (the caller's promise), so the place lies inside the borrowed
        // slice and holds an initialised `T`; no one else touches it now (the caller's promise).
        unsafe { *self.ptr.add(i) = value };
    }
}

/// One task's part of a slice cut into runs by [`run_writers`]: a run per bucket, filled from
/// its start in push order.
pub(super) struct RunWriter<'a, T> {
    out: SharedSlice<'a, T>,
    /// Per bucket, `(next place, end of the run)`, positions in the whole slice.
    runs: Vec<(u32, u32)>,
}

/// Cuts `out` into runs for `counts.len()` tasks and `counts[0].len()` buckets: for each bucket
/// in order, for each task in order, a run of `counts[task][bucket]` places (so equal buckets of
/// earlier tasks come first, as a stable counting sort places them). Returns one writer per task,
/// in task order, for the tasks to fill their runs side by side.
///
/// # Panics
/// When the tasks have different numbers of buckets, when the counts do not add up to exactly
/// `out.len()`, or when `out` has more than `u32::MAX` elements.
pub(super) fn run_writers<'a, T: Send>(out: &'a mut [T], counts: &[Vec<u32>]) -> Vec<RunWriter<'a, T>> {
    let buckets = counts.first().map_or(0, Vec::len);
    assert!(
        counts.iter().all(|c| c.len() == buckets),
        "run_writers: tasks with different numbers of buckets"
    );
    assert!(
        u32::try_from(out.len()).is_ok(),
        "run_writers: {} places do not fit u32 positions",
        out.len()
    );
    let total: u64 = counts.iter().flatten().map(|&c| c as u64).sum();
    assert_eq!(
        total,
        out.len() as u64,
        "run_writers: the counts must cover the output exactly"
    );
    let mut runs = vec![vec![(0u32, 0u32); buckets]; counts.len()];
    // The sum is at most `out.len()`, which fits `u32` (both checked above), so nothing overflows.
    let mut at = 0u32;
    for b in 0..buckets {
        for (t, c) in counts.iter().enumerate() {
            runs[t][b] = (at, at + c[b]);
            at += c[b];
        }
    }
    let ptr = out.as_mut_ptr();
    let len = out.len();
    runs.into_iter()
        .map(|runs| RunWriter {
            out: SharedSlice {
                ptr,
                len,
                _borrow: PhantomData,
            },
            runs,
        })
        .collect()
}

impl<T> RunWriter<'_, T> {
    /// Writes `value` at the next place of `bucket`'s run.
    ///
    /// # Panics
    /// When `bucket` is not a bucket of the writer or its run is already full.
    #[inline(always)]
    pub(super) fn push(&mut self, bucket: usize, value: T) {
        let run = &mut self.runs[bucket];
        assert!(run.0 < run.1, "run_writers: bucket {bucket}'s run is full");
        // SAFETY: `run.0 < run.1 <= len` (the runs lie end to end inside `0..len`), so the place
        // is in bounds. The runs of all writers are disjoint and each belongs to one writer, which
        // `&mut self` keeps on one thread at a time; every writer borrows the slice it was cut
        // from exclusively (`'a`, shared only among the writers), so no one else reads or writes
        // the place meanwhile.
        unsafe { self.out.write(run.0 as usize, value) };
        run.0 += 1;
    }
}

/// Writes `value(k)` to `out[indices[k]]` for every `k`, chunks of `per_task` indices in parallel
/// on rayon's current pool; the other elements of `out` keep their values. The result does not
/// depend on the thread count (every place is written at most once).
///
/// # Panics
/// When an index is not below `out.len()` or occurs twice (checked before anything is written),
/// or when `value` panics.
pub(super) fn scatter_distinct<T: Send>(
    out: &mut [T],
    indices: &[u32],
    per_task: usize,
    value: impl Fn(usize) -> T + Sync,
) {
    // One byte per place: the marks of neighbouring indices do not depend on each other (a bit
    // map's read-modify-write of one word did, and cost three times as much).
    let mut seen = vec![false; out.len()];
    for &i in indices {
        let Some(mark) = seen.get_mut(i as usize) else {
            panic!("scatter_distinct: index {i} beyond the {} places", out.len());
        };
        assert!(!*mark, "scatter_distinct: index {i} occurs twice");
        *mark = true;
    }
    drop(seen);
    let out = SharedSlice::new(out);
    let out = &out;
    let per_task = per_task.max(1);
    indices
        .par_chunks(per_task)
        .enumerate()
        .for_each(|(chunk, indices)| {
            let first = chunk * per_task;
            for (k, &i) in indices.iter().enumerate() {
                let v = value(first + k);
                // SAFETY: every index is below `out.len()` and occurs once (both checked above),
                // so no two writes, in this task or another, touch the same place; the slice is
                // borrowed exclusively for the whole call.
                unsafe { out.write(i as usize, v) };
            }
        });
}

/// Defines `$name`, which runs `$kernel` (an `#[inline(always)]` function of the same arguments)
/// compiled for AVX2 when the CPU has it (x86-64; std detects it once and caches the answer) and
/// for the build's baseline otherwise. The kernels are plain loops over [`super::Lanes`] that the
/// compiler vectorises: eight lanes in one register with AVX2, in two without. The arithmetic is
/// the same either way (no fused multiply-add is introduced), so results do not depend on the CPU.
///
/// The kernel must be a safe function (an `unsafe fn` does not compile here), and the AVX2 copy
/// is a local function called only after the detection, so no use of the macro can run AVX2 code
/// on a CPU without it.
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn catch<R>(f: impl FnOnce() -> R) -> bool {
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).is_err()
    }

    #[test]
    fn run_writers_fill_their_runs_in_bucket_then_task_order() {
        // Two tasks, three buckets: bucket 0 of task 0 (2), of task 1 (1), bucket 1 (0, 2), ...
        let counts = vec![vec![2, 0, 1], vec![1, 2, 0]];
        let mut out = vec![0u32; 6];
        let mut writers = run_writers(&mut out, &counts);
        let mut second = writers.pop().unwrap();
        let mut first = writers.pop().unwrap();
        second.push(1, 20);
        first.push(0, 1);
        second.push(0, 10);
        first.push(2, 3);
        second.push(1, 21);
        first.push(0, 2);
        assert!(catch(|| first.push(0, 9)), "a full run refuses a push");
        assert!(catch(|| first.push(3, 9)), "no bucket 3");
        drop((first, second));
        assert_eq!(out, vec![1, 2, 10, 20, 21, 3]);
    }

    #[test]
    fn run_writers_refuse_counts_that_do_not_cover_the_output() {
        let mut out = vec![0u8; 4];
        assert!(catch(|| run_writers(&mut out, &[vec![1, 1], vec![1, 0]]).len()));
        assert!(catch(|| run_writers(&mut out, &[vec![3, 3]]).len()));
        assert!(catch(|| run_writers(&mut out, &[vec![2, 2], vec![0]]).len()));
        assert!(catch(|| run_writers(&mut out, &[vec![u32::MAX, 5]]).len()));
        assert_eq!(run_writers(&mut out, &[vec![2, 2]]).len(), 1);
        assert!(run_writers(&mut [0u8; 0], &[]).is_empty());
    }

    #[test]
    fn scatter_distinct_refuses_bad_indices_before_writing() {
        let mut out = vec![7u64; 4];
        assert!(catch(|| scatter_distinct(&mut out, &[0, 2, 4], 1, |k| k as u64)));
        assert!(catch(|| scatter_distinct(&mut out, &[3, 1, 3], 1, |k| k as u64)));
        assert_eq!(out, vec![7; 4], "nothing was written");
        // Values that own memory: the old ones are dropped, the untouched ones kept.
        let mut owned: Vec<String> = (0..4).map(|i| i.to_string()).collect();
        scatter_distinct(&mut owned, &[2, 0], 1, |k| format!("k{k}"));
        assert_eq!(owned, vec!["k1", "1", "k0", "3"]);
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 64,
            rng_seed: proptest::test_runner::RngSeed::Fixed(18),
            failure_persistence: None,
            ..Default::default()
        })]

        /// The parallel scatter writes what a serial loop writes, for any permutation of a subset
        /// of the places, chunk size and thread count.
        #[test]
        fn scatter_distinct_equals_the_serial_loop(
            order in Just((0..300u32).collect::<Vec<_>>()).prop_shuffle(),
            keep in 0usize..300,
            per_task in 1usize..40,
            threads in 1usize..4,
        ) {
            let indices = &order[..keep];
            let mut expected = vec![u32::MAX; 300];
            for (k, &i) in indices.iter().enumerate() {
                expected[i as usize] = 3 * k as u32;
            }
            let mut got = vec![u32::MAX; 300];
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| scatter_distinct(&mut got, indices, per_task, |k| 3 * k as u32));
            prop_assert_eq!(got, expected);
        }

        /// Runs filled by tasks in parallel equal a stable counting sort by bucket.
        #[test]
        fn run_writers_make_a_stable_counting_sort(
            values in prop::collection::vec((0usize..7, any::<u16>()), 0..400),
            per_task in 1usize..50,
        ) {
            let chunks: Vec<&[(usize, u16)]> = values.chunks(per_task).collect();
            let counts: Vec<Vec<u32>> = chunks
                .iter()
                .map(|c| {
                    let mut h = vec![0u32; 7];
                    for &(b, _) in c.iter() {
                        h[b] += 1;
                    }
                    h
                })
                .collect();
            let mut out = vec![(0usize, 0u16); values.len()];
            let writers = run_writers(&mut out, &counts);
            chunks.into_par_iter().zip(writers).for_each(|(chunk, mut w)| {
                for &v in chunk {
                    w.push(v.0, v);
                }
            });
            let mut expected = values.clone();
            expected.sort_by_key(|v| v.0);
            prop_assert_eq!(out, expected);
        }
    }
}

//! Scheduling helpers for the planner's short parallel steps on rayon's current pool: entering the
//! pool for a whole plan, optionally keeping the pool's workers awake between the loops of one
//! plan, and running a few items of very different sizes largest first.
//!
//! A plan is a chain of short parallel loops (chunks of grid cells, objects, centre shifts) with
//! short serial steps between them. [`in_pool`] runs the whole plan on one of the pool's workers,
//! so each loop starts on the thread that reaches it. Between the loops rayon parks an idle worker
//! after a few dozen rounds of looking for work (on its own condition variable, using no CPU), and
//! the next loop must wake it (a futex call; on a virtual machine the idle virtual CPU must also
//! be scheduled again by the host): on the real HAF cloud on two cores the second worker was
//! parked and woken about 19 times per plan. That is the default, and costs no CPU on idle cores.
//!
//! [`with_workers_awake`] (opt-in: the planner's `workers.keep_awake` setting) keeps every other
//! worker of the current pool looking for work (stealing and running the computation's jobs as
//! soon as they appear) while the computation runs, as OpenMP runtimes spin between parallel
//! regions. It burns those cores while it lasts, so each keeper is bounded twice: a keeper that
//! has found no job for [`KeepAwake::idle`] returns to rayon, whose own sleep parks the worker
//! (no spinning) until rayon wakes it for new work; and none runs longer than [`KeepAwake::max`].
//! The result does not depend on it: the jobs and their order of results are the same; only who
//! runs them, and how soon, changes.
//!
//! A keeper may also be taken up by a worker that waits inside a parallel loop for its other
//! half (rayon's workers look for any job while they wait); the waiting loop then resumes only
//! when the keeper returns. So a keeper never spins on a thread with a body in progress, and never
//! for longer than its bounds: two plans side by side (a campaign) whose loops each wait under
//! the other's keeper are held up for at most that long instead of for ever.

use std::cell::Cell;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

/// The longest a keeper spins by default ([`KeepAwake::max`]): a few plans' worth of a
/// paper-sized cloud on two cores (docs/performance.md, "The planner on both cores"); a longer
/// body runs on without keepers.
pub(crate) const KEEPER_MAX: std::time::Duration = std::time::Duration::from_millis(25);

/// How long by default a keeper looks for work without finding any before it returns to rayon's
/// own sleep ([`KeepAwake::idle`]): a few of a plan's serial steps between two loops (most take
/// well under a millisecond on two cores), and a hundredth of the longest plan.
pub(crate) const KEEPER_IDLE: std::time::Duration = std::time::Duration::from_millis(1);

/// The bounds of [`with_workers_awake`]'s keepers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct KeepAwake {
    /// A keeper that has found no job for this long returns (rayon then parks the worker until it
    /// has work for it).
    pub idle: std::time::Duration,
    /// No keeper runs longer than this.
    pub max: std::time::Duration,
}

impl Default for KeepAwake {
    fn default() -> Self {
        KeepAwake {
            idle: KEEPER_IDLE,
            max: KEEPER_MAX,
        }
    }
}

thread_local! {
    /// How many [`with_workers_awake`] bodies are in progress on this thread (nested ones count).
    static BODIES_HERE: Cell<u32> = const { Cell::new(0) };
}

/// Runs `body` on one of rayon's current pool's workers (as `rayon::scope` does: from outside a
/// pool, on the global pool, the caller blocked until it returns) and, with `keep` given, while
/// the pool's other workers are kept awake ([`with_workers_awake`]). Without `keep` no thread
/// waits by spinning beyond rayon's own short search for work before it sleeps.
pub(crate) fn in_pool<R: Send>(keep: Option<KeepAwake>, body: impl FnOnce() -> R + Send) -> R {
    match keep {
        Some(k) => with_workers_awake(k, body),
        None => rayon::scope(|_| body()),
    }
}

/// Runs `body` inside rayon's current pool (as `rayon::scope` does) while the pool's other
/// workers, one keeper job each (a broadcast), spin looking for work instead of parking; a keeper returns when
/// `body` has returned, when it has found no job for `keep.idle`, or after `keep.max`. With one
/// thread it is `rayon::scope` alone.
///
/// The keepers burn the other cores while they run: meant for computations of milliseconds that
/// are made of many parallel loops (a plan), not for long ones.
pub(crate) fn with_workers_awake<R: Send>(keep: KeepAwake, body: impl FnOnce() -> R + Send) -> R {
    with_keepers_marked(&AtomicU64::new(0), keep, body)
}

/// [`with_workers_awake`], with bit i of `kept` set while worker i runs one of its keepers (at
/// most one per worker; workers 64 and up get none).
fn with_keepers_marked<R: Send>(kept: &AtomicU64, keep: KeepAwake, body: impl FnOnce() -> R + Send) -> R {
    let done = AtomicBool::new(false);
    rayon::scope(|s| {
        if rayon::current_num_threads() > 1 {
            // One keeper on every worker (a broadcast job is run by its own worker only, so one
            // spinning keeper cannot use up the others'); the body's own thread returns from its
            // keeper at once.
            s.spawn_broadcast(|_, _| keep_looking(&done, kept, keep));
        }
        let _end = BodyInProgress::start(&done);
        body()
    })
}

/// `f(i)` for every `i` in `0..costs.len()`, on rayon's current pool, items started costliest
/// first (`costs[i]`: any estimate of item `i`'s work; ties in index order) by whichever worker is
/// free; the results in index order.
///
/// For a few items of very different sizes (the mesh's point groups, the objects of a scene):
/// rayon's `par_iter` hands each worker a contiguous half of the items, so the largest item may
/// start last on one worker while the other has run out; taking the items from one shared list,
/// largest first, is the classic longest-processing-time rule (within 4/3 of the best schedule).
/// The results do not depend on which worker ran which item.
pub(crate) fn map_costliest_first<T: Send + Sync>(costs: &[usize], f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let n = costs.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&i| std::cmp::Reverse(costs[i]));
    let next = AtomicUsize::new(0);
    let results: Vec<OnceLock<T>> = (0..n).map(|_| OnceLock::new()).collect();
    let drain = || {
        loop {
            let k = next.fetch_add(1, Ordering::Relaxed);
            let Some(&i) = order.get(k) else {
                break;
            };
            // Each index is taken once, so its cell is empty here.
            let _ = results[i].set(f(i));
        }
    };
    rayon::scope(|s| {
        for _ in 1..rayon::current_num_threads().min(n) {
            s.spawn(|_| drain());
        }
        drain();
    });
    results
        .into_iter()
        .map(|r| r.into_inner().expect("every item was taken by a worker"))
        .collect()
}

/// Marks a body in progress on this thread; on drop (also when the body panics, so that the
/// keepers stop and the scope can end) unmarks it and tells the keepers to stop.
struct BodyInProgress<'a> {
    done: &'a AtomicBool,
}

impl<'a> BodyInProgress<'a> {
    fn start(done: &'a AtomicBool) -> Self {
        BODIES_HERE.with(|n| n.set(n.get() + 1));
        BodyInProgress { done }
    }
}

impl Drop for BodyInProgress<'_> {
    fn drop(&mut self) {
        BODIES_HERE.with(|n| n.set(n.get() - 1));
        self.done.store(true, Ordering::Release);
    }
}

/// A keeper: runs other jobs of the pool, or spins, until `done`, until it has found no job for
/// `keep.idle`, or for `keep.max`. Returns at once on a worker that already runs a keeper, and on
/// a thread with a body in progress (its own body's thread, which would otherwise wait here for
/// its own end; and any other: two bodies each under the other's keeper would wait for each
/// other). Once it returns the worker is rayon's again, which parks it when it finds no work.
fn keep_looking(done: &AtomicBool, kept: &AtomicU64, keep: KeepAwake) {
    let Some(me) = rayon::current_thread_index() else {
        return;
    };
    if me >= 64 || BODIES_HERE.with(|n| n.get()) > 0 {
        return;
    }
    let bit = 1u64 << me;
    if kept.fetch_or(bit, Ordering::AcqRel) & bit != 0 {
        return;
    }
    let start = std::time::Instant::now();
    let mut last_job = start;
    let mut rounds = 0u32;
    let mut ran_one = false;
    while !done.load(Ordering::Acquire) {
        if rayon::yield_now() == Some(rayon::Yield::Executed) {
            ran_one = true;
        } else {
            std::hint::spin_loop();
        }
        rounds = rounds.wrapping_add(1);
        if rounds.is_multiple_of(256) {
            let now = std::time::Instant::now();
            if std::mem::take(&mut ran_one) {
                last_job = now;
            }
            if now - start > keep.max || now - last_job > keep.idle {
                break;
            }
        }
    }
    kept.fetch_and(!bit, Ordering::AcqRel);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;
    use std::sync::mpsc;
    use std::time::Duration;

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    /// Runs `f` on another thread and fails the test if it has not finished within a minute
    /// (a keeper that never stops would hang the test instead of failing it).
    fn within_a_minute<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let _ = tx.send(f());
        });
        rx.recv_timeout(Duration::from_secs(60))
            .expect("with_workers_awake did not return within a minute")
    }

    fn work(n: u64) -> u64 {
        (0..n).into_par_iter().map(|i| i * i % 7).sum()
    }

    #[test]
    fn returns_the_body_result_on_any_pool_and_outside_one() {
        let expected = work(100_000);
        assert_eq!(
            with_workers_awake(KeepAwake::default(), || work(100_000)),
            expected
        );
        for threads in [1, 2, 3, 8] {
            let got = within_a_minute(move || {
                pool(threads).install(|| with_workers_awake(KeepAwake::default(), || work(100_000)))
            });
            assert_eq!(got, expected, "{threads} threads");
        }
    }

    #[test]
    fn a_keeper_gives_up_after_its_longest_spin() {
        let kept = AtomicU64::new(0);
        let wait_for = |what: &dyn Fn() -> bool, limit: Duration| {
            let t = std::time::Instant::now();
            while !what() && t.elapsed() < limit {
                std::thread::sleep(Duration::from_millis(1));
            }
            what()
        };
        let (started, stopped_early) = pool(2).install(|| {
            let keep = KeepAwake {
                idle: KEEPER_MAX,
                max: KEEPER_MAX,
            };
            with_keepers_marked(&kept, keep, || {
                // The other worker takes up its keeper, which then stops on its own although this
                // body is still running.
                let started = wait_for(&|| kept.load(Ordering::Acquire) != 0, Duration::from_secs(5));
                let stopped = wait_for(&|| kept.load(Ordering::Acquire) == 0, KEEPER_MAX * 40);
                (started, stopped)
            })
        });
        assert!(started, "a keeper ran");
        assert!(stopped_early, "the keeper stopped while the body ran on");
    }

    #[test]
    fn a_keeper_that_finds_no_work_returns_before_its_longest_spin() {
        // The body runs no parallel loop, so the keeper finds no job: it returns after `idle`,
        // long before `max` (a body of 30 s would otherwise hold it that long). `idle` is long
        // enough that the body's polling sees the keeper even when the machine is loaded (a
        // sleep of 200 µs can last milliseconds there).
        let kept = AtomicU64::new(0);
        let keep = KeepAwake {
            idle: Duration::from_millis(250),
            max: Duration::from_secs(30),
        };
        let (started, stopped) = within_a_minute(move || {
            pool(2).install(|| {
                with_keepers_marked(&kept, keep, || {
                    let t = std::time::Instant::now();
                    let mut started = false;
                    while t.elapsed() < Duration::from_secs(20) {
                        let k = kept.load(Ordering::Acquire);
                        started |= k != 0;
                        if started && k == 0 {
                            return (true, true);
                        }
                        std::thread::sleep(Duration::from_micros(200));
                    }
                    (started, false)
                })
            })
        });
        assert!(started, "a keeper ran");
        assert!(stopped, "the idle keeper returned while the body ran on");
    }

    #[test]
    fn in_pool_returns_the_body_result_with_and_without_keepers() {
        for threads in [1, 2, 4] {
            for keep in [None, Some(KeepAwake::default())] {
                let got = within_a_minute(move || pool(threads).install(|| in_pool(keep, || work(50_000))));
                assert_eq!(got, work(50_000), "{threads} threads, {keep:?}");
            }
        }
        assert_eq!(in_pool(None, || work(1_000)), work(1_000));
    }

    #[test]
    fn keepers_stop_and_leave_no_marks() {
        within_a_minute(|| {
            pool(4).install(|| {
                for _ in 0..20 {
                    assert_eq!(
                        with_workers_awake(KeepAwake::default(), || work(10_000)),
                        work(10_000)
                    );
                }
                // Every worker is free again: a job on each of them finishes.
                let seen: Vec<usize> = rayon::broadcast(|ctx| {
                    assert_eq!(BODIES_HERE.with(|n| n.get()), 0);
                    ctx.index()
                });
                assert_eq!(seen, vec![0, 1, 2, 3]);
            })
        });
    }

    #[test]
    fn nested_and_concurrent_bodies_finish() {
        // Bodies running side by side on every worker, each with nested parallel loops and a
        // nested body: none waits for ever for another's keepers (a stress test: such a wait
        // needs two workers to steal each other's keepers at the wrong moment).
        for (threads, bodies) in [(2, 1000u64), (4, 400)] {
            let sums = within_a_minute(move || {
                pool(threads).install(|| {
                    (0..bodies)
                        .into_par_iter()
                        .map(|i| {
                            with_workers_awake(KeepAwake::default(), || {
                                work(2_000 + i) + with_workers_awake(KeepAwake::default(), || work(500))
                            })
                        })
                        .collect::<Vec<_>>()
                })
            });
            let expected: Vec<u64> = (0..bodies).map(|i| work(2_000 + i) + work(500)).collect();
            assert_eq!(sums, expected, "{threads} threads");
        }
    }

    #[test]
    fn costliest_first_returns_every_result_in_index_order() {
        let costs = [5usize, 0, 900, 5, 17, 900, 1, 3, 250, 0, 42];
        let expected: Vec<u64> = (0..costs.len())
            .map(|i| work(1_000 + 100 * i as u64) + i as u64)
            .collect();
        for threads in [1, 2, 4, 16] {
            let got = within_a_minute(move || {
                pool(threads).install(|| {
                    with_workers_awake(KeepAwake::default(), || {
                        map_costliest_first(&costs, |i| work(1_000 + 100 * i as u64) + i as u64)
                    })
                })
            });
            assert_eq!(got, expected, "{threads} threads");
        }
        assert!(map_costliest_first(&[], |i| i).is_empty());
        // Outside any pool, and with every cost the same.
        assert_eq!(
            map_costliest_first(&[1; 7], |i| i * i),
            vec![0, 1, 4, 9, 16, 25, 36]
        );
    }

    #[test]
    fn costliest_first_starts_the_largest_item_first() {
        // On one thread the items run one after another, in the order taken.
        let taken = std::sync::Mutex::new(Vec::new());
        pool(1).install(|| {
            map_costliest_first(&[3, 10, 3, 7], |i| taken.lock().unwrap().push(i));
        });
        assert_eq!(
            taken.into_inner().unwrap(),
            vec![1, 3, 0, 2],
            "largest first, ties in index order"
        );
    }

    #[test]
    fn a_panicking_body_stops_its_keepers_and_the_panic_reaches_the_caller() {
        let outcome = within_a_minute(|| {
            pool(3).install(|| {
                std::panic::catch_unwind(|| {
                    with_workers_awake(KeepAwake::default(), || {
                        work(1_000);
                        panic!("body failed");
                    })
                })
                .is_err()
            })
        });
        assert!(outcome, "the panic propagates");
        // The pool still works afterwards.
        assert_eq!(
            within_a_minute(|| pool(3).install(|| with_workers_awake(KeepAwake::default(), || work(1_000)))),
            work(1_000)
        );
    }
}

//! Issue 18: a library user who calls `plan` in a loop sees no core busy beyond the ones doing
//! the plan's work. With the default settings, plans on a rayon pool of 8 threads, and reads every
//! worker's own CPU clock (`CLOCK_THREAD_CPUTIME_ID`, inside each worker by `pool.broadcast`)
//! before and after: the workers together must use about the CPU time the same plans need on one
//! thread, not the CPU the pool's eight threads could burn while the plans run.
//!
//! The criterion, `ratio = CPU of the 8 workers / CPU of the same plans on a 1-thread pool`, is a
//! count of CPU seconds, not a timing, so it holds on an idle or a loaded machine of any size:
//! parallel overhead (splitting, stealing, rayon's short search for work before a worker sleeps)
//! keeps it near 1, while workers spinning for the plan (`workers.keep_awake`, here with the
//! widest bounds, as the planner did before it was opt-in: each keeper spins until the plan ends,
//! a plan on a loaded machine taking longer than the former 25 ms limit) add
//! the whole plan's duration per spinning worker, as far as the machine's cores let them run (on
//! two cores, with the plan's serial steps sharing them with seven spinners: several times the
//! plan's own CPU). The second assertion shows that spinning is caught, so the first cannot pass
//! for want of a measurement.
#![cfg(all(target_os = "linux", target_env = "gnu"))]

use graspsim::cloud::PointCloud;
use graspsim::cloud::synthetic::synthetic_table_scene;
use graspsim::grasp::GripperSpec;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner, PlannerSettings, WorkerSettings};
use std::time::{Duration, Instant};

/// This thread's CPU time.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_THREAD_CPUTIME_ID is supported on Linux.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// Each worker's CPU clock, by worker index.
fn worker_cpu(pool: &rayon::ThreadPool) -> Vec<Duration> {
    pool.broadcast(|_| thread_cpu())
}

/// What `plans` plans on `pool` cost: each worker's CPU time and the wall time.
struct Cost {
    per_worker: Vec<Duration>,
    wall: Duration,
}

impl Cost {
    fn cpu(&self) -> Duration {
        self.per_worker.iter().sum()
    }
}

/// Plans `cloud` `plans` times in a loop inside `pool.install` (after one plan to warm up).
fn cost(pool: &rayon::ThreadPool, settings: &PlannerSettings, cloud: &PointCloud, plans: usize) -> Cost {
    let planner = PaperPlanner::new(settings.clone());
    let gripper = GripperSpec::default_hand();
    let objects = pool.install(|| planner.plan(cloud, &gripper).unwrap().objects.len());
    assert!(objects >= 3, "the synthetic scene plans its objects ({objects})");
    let before = worker_cpu(pool);
    let t = Instant::now();
    pool.install(|| {
        for _ in 0..plans {
            let plan = planner.plan(cloud, &gripper).unwrap();
            assert_eq!(plan.objects.len(), objects);
        }
    });
    let wall = t.elapsed();
    let after = worker_cpu(pool);
    Cost {
        per_worker: after
            .iter()
            .zip(&before)
            .map(|(a, b)| a.saturating_sub(*b))
            .collect(),
        wall,
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}

#[test]
fn idle_workers_use_no_cpu_unless_asked_to_keep_awake() {
    let (cloud, _) = synthetic_table_scene(15_000, 7);
    let plans = 20;
    let default = PlannerSettings::default();
    assert!(!default.workers.keep_awake, "off by default");
    let spinning = PlannerSettings {
        workers: WorkerSettings {
            keep_awake: true,
            idle_us: 25_000,
            max_ms: 1000,
        },
        ..PlannerSettings::default()
    };

    let one = cost(&pool(1), &default, &cloud, plans);
    let eight = pool(8);
    let off = cost(&eight, &default, &cloud, plans);
    let on = cost(&eight, &spinning, &cloud, plans);
    let ratio = |c: &Cost| c.cpu().as_secs_f64() / one.cpu().as_secs_f64();
    let show = |c: &Cost| {
        format!(
            "{:.1} ms CPU in {:.1} ms wall (ratio {:.2}), per worker {:?} ms",
            c.cpu().as_secs_f64() * 1e3,
            c.wall.as_secs_f64() * 1e3,
            ratio(c),
            c.per_worker
                .iter()
                .map(|d| (d.as_secs_f64() * 1e4).round() / 10.0)
                .collect::<Vec<_>>()
        )
    };
    let report = format!(
        "{plans} plans: 1 thread {:.1} ms CPU; 8 threads, default: {}; 8 threads, kept awake: {}",
        one.cpu().as_secs_f64() * 1e3,
        show(&off),
        show(&on)
    );
    println!("{report}");
    assert!(
        one.cpu() > Duration::from_millis(20),
        "the plans do measurable work: {report}"
    );
    // Default: the eight workers together use about what the plans need on one thread (plus
    // parallel overhead): idle workers are parked, not spinning.
    // (Measured on a loaded 2-core VM: 1.02-1.29.)
    assert!(
        ratio(&off) < 1.75,
        "idle workers used CPU with the default settings: {report}"
    );
    // Kept awake: the idle workers spin for the plans and the same measurement sees it (there:
    // 2.99, the spinners sharing two cores with the plans' own threads and other processes).
    assert!(
        ratio(&on) > 2.0 && ratio(&on) > 1.5 * ratio(&off),
        "spinning workers were not seen by the CPU clocks: {report}"
    );
}

//! The whole paper planner on `synthetic_table_scene` (five objects on a table, one viewpoint) at
//! 50k, 200k and 1M points on one core, and the rotation sweep of stage 4 alone, per object.
//!
//! `cargo bench --bench planner`. Before each size, one run's `StageTimings` (the paper's Table 1
//! rows) are printed, so the time of every stage is visible next to criterion's total.
//! Targets: the whole planner ≤ 75 ms at 200k points on one core; the sweep ≤ 2 ms per object.

use std::hint::black_box;
use std::time::Duration;

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use graspsim::cloud::preprocess::preprocess;
use graspsim::cloud::synthetic::synthetic_table_scene;
use graspsim::grasp::collision::ObstacleSet;
use graspsim::grasp::planner::{GraspPlanner, PaperPlanner, PlannerSettings};
use graspsim::grasp::points::grasp_points_with;
use graspsim::grasp::pose::{AxisFrame, PlannerHands, sweep};
use graspsim::grasp::{GraspPlan, GripperSpec};
use graspsim::segment::segment;

fn one_thread() -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool")
}

fn print_timings(n: usize, plan: &GraspPlan) {
    let t = &plan.timings_ms;
    eprintln!(
        "{n} points, {} objects ({} feasible): filter {:.1} smooth {:.1} mesh {:.1} segmentation {:.1} \
         grasp_points {:.2} grasp_angle {:.2} overall {:.1} ms",
        plan.objects.len(),
        plan.objects.iter().filter(|o| o.grasp.feasible).count(),
        t.filter,
        t.smooth,
        t.mesh,
        t.segmentation,
        t.grasp_points,
        t.grasp_angle,
        t.overall
    );
}

fn whole_planner(c: &mut Criterion) {
    // As the CLI does: freed memory stays in the heap (see graspsim::heap).
    graspsim::heap::keep_freed_memory();
    let pool = one_thread();
    let gripper = GripperSpec::default_hand();
    let planner = PaperPlanner::default();
    let mut group = c.benchmark_group("paper_planner");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    for n in [50_000usize, 200_000, 1_000_000] {
        let (cloud, _) = synthetic_table_scene(n, 1);
        pool.install(|| print_timings(n, &planner.plan(&cloud, &gripper).expect("plans")));
        group.bench_with_input(BenchmarkId::from_parameter(n), &cloud, |b, cloud| {
            pool.install(|| b.iter(|| black_box(planner.plan(black_box(cloud), &gripper).expect("plans"))))
        });
    }
    group.finish();
}

fn sweep_per_object(c: &mut Criterion) {
    // As the CLI does: freed memory stays in the heap (see graspsim::heap).
    graspsim::heap::keep_freed_memory();
    let gripper = GripperSpec::default_hand();
    let s = PlannerSettings::default();
    let (cloud, _) = synthetic_table_scene(200_000, 1);
    let (pre, _, _) = preprocess(&cloud, &s.filter, &s.smooth);
    let seg = segment(&pre, &s.segment).expect("segments");
    let objects: Vec<Vec<_>> = seg
        .objects
        .iter()
        .map(|idx| idx.iter().map(|&i| pre.points[i]).collect())
        .collect();
    let collision = &s.pose.collision;
    let obstacles = ObstacleSet::new(
        objects.iter().enumerate().map(|(j, p)| (j as u32, p.as_slice())),
        collision,
    );
    let mut group = c.benchmark_group("sweep_200k");
    for (j, pts) in objects.iter().enumerate() {
        let own = Some(j as u32);
        let gp = grasp_points_with(
            pts,
            &seg.up,
            seg.table.as_ref(),
            &gripper,
            &s.points,
            collision,
            &obstacles,
            own,
        );
        let Some(frame) = AxisFrame::new(&gp.p1, &gp.p2, &seg.up) else {
            continue;
        };
        let hands = PlannerHands::new(&gripper, gp.width_m, collision);
        let r = sweep(&frame, &hands, &obstacles, own, seg.table.as_ref(), &s.pose);
        eprintln!(
            "object {j}: {} points, {} candidates, {} rolls, free range {:?}",
            pts.len(),
            r.n_candidates,
            r.rolls_deg.len(),
            r.free_range_deg
        );
        group.bench_function(BenchmarkId::new("object", j), |b| {
            b.iter(|| {
                black_box(sweep(
                    &frame,
                    &hands,
                    &obstacles,
                    own,
                    seg.table.as_ref(),
                    &s.pose,
                ))
            })
        });
        group.bench_function(BenchmarkId::new("grasp_points", j), |b| {
            b.iter(|| {
                black_box(grasp_points_with(
                    pts,
                    &seg.up,
                    seg.table.as_ref(),
                    &gripper,
                    &s.points,
                    collision,
                    &obstacles,
                    own,
                ))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, sweep_per_object, whole_planner);
criterion_main!(benches);

//! Stages 1 and 2 of the planner (paper's Table 1 rows filter, smooth, mesh, segmentation) on the
//! synthetic five-object table scene at 50k, 200k and 1M points, default settings, on a rayon pool of
//! one thread (the stages' parallel loops then run serially).
//!
//! `cargo bench --bench preprocess`; each group has one entry per cloud size.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use graspsim::cloud::PointCloud;
use graspsim::cloud::filter::{FilterSettings, filter};
use graspsim::cloud::preprocess::preprocess_full;
use graspsim::cloud::smooth::{SmoothSettings, mls_smooth};
use graspsim::cloud::synthetic::synthetic_table_scene;
use graspsim::math::Point3;
use graspsim::segment::{SegmentSettings, filter_long_edges, segment, triangulate, view_projection};
use std::hint::black_box;

const SIZES: [usize; 3] = [50_000, 200_000, 1_000_000];

/// Inputs of each stage for one cloud size.
struct Stage {
    n: usize,
    raw: PointCloud,
    filtered: Vec<Point3>,
    preprocessed: PointCloud,
    /// Points above the table (what the mesh step triangulates).
    objects: Vec<Point3>,
}

fn stages() -> Vec<Stage> {
    SIZES
        .iter()
        .map(|&n| {
            let (raw, _) = synthetic_table_scene(n, 1);
            let kept = filter(&raw, &FilterSettings::default());
            let filtered = kept.iter().map(|&i| raw.points[i]).collect();
            let preprocessed =
                preprocess_full(&raw, &FilterSettings::default(), &SmoothSettings::default()).cloud;
            let seg = segment(&preprocessed, &SegmentSettings::default()).expect("segments");
            let table = seg.table.expect("table found");
            let margin = SegmentSettings::default().table_margin_m;
            let objects = preprocessed
                .points
                .iter()
                .copied()
                .filter(|p| table.signed_distance(p) > margin)
                .collect();
            Stage {
                n,
                raw,
                filtered,
                preprocessed,
                objects,
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    // As the CLI does: freed memory stays in the heap (see graspsim::heap).
    graspsim::heap::keep_freed_memory();
    // One thread: the filter and the smoothing would otherwise run on all cores (rayon). Each
    // timed call runs inside the one-thread pool (criterion itself stays on the main thread).
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let one = |f: &mut (dyn FnMut() + Send)| pool.install(f);
    let stages = stages();
    let (fs, ss, seg) = (
        FilterSettings::default(),
        SmoothSettings::default(),
        SegmentSettings::default(),
    );
    let mut group = c.benchmark_group("filter");
    group.sample_size(10);
    for s in &stages {
        group.bench_with_input(BenchmarkId::from_parameter(s.n), &s.raw, |b, raw| {
            b.iter(|| one(&mut || drop(black_box(filter(black_box(raw), &fs)))))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("smooth");
    group.sample_size(10);
    for s in &stages {
        group.bench_with_input(BenchmarkId::from_parameter(s.n), &s.filtered, |b, pts| {
            b.iter(|| one(&mut || drop(black_box(mls_smooth(black_box(pts), &ss)))))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("mesh");
    group.sample_size(10);
    for s in &stages {
        let vp = s.raw.viewpoint;
        group.bench_with_input(BenchmarkId::from_parameter(s.n), &s.objects, |b, pts| {
            b.iter(|| {
                one(&mut || {
                    let proj = view_projection(black_box(pts), vp, Some(graspsim::math::world_up()));
                    black_box(filter_long_edges(pts, &triangulate(pts, &proj), seg.max_edge_m));
                })
            })
        });
    }
    group.finish();

    let mut group = c.benchmark_group("segmentation");
    group.sample_size(10);
    for s in &stages {
        group.bench_with_input(BenchmarkId::from_parameter(s.n), &s.preprocessed, |b, cloud| {
            b.iter(|| one(&mut || drop(black_box(segment(black_box(cloud), &seg).expect("segments")))))
        });
    }
    group.finish();

    let mut group = c.benchmark_group("stages_1_and_2");
    group.sample_size(10);
    for s in &stages {
        group.bench_with_input(BenchmarkId::from_parameter(s.n), &s.raw, |b, raw| {
            b.iter(|| {
                one(&mut || {
                    let pre = preprocess_full(black_box(raw), &fs, &ss);
                    black_box(segment(&pre.cloud, &seg).expect("segments"));
                })
            })
        });
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_secs(1))
        .measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);

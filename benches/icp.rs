//! ICP and normal estimation on the synthetic table-top scene of `tests/icp.rs`: about 100k
//! source points onto 100k target points, 1 cm / 2° calibration error, σ = 1 mm on both clouds,
//! rayon pools of 1 and 2 threads.
//!
//! `cargo bench --bench icp`. Prints the pose error each ICP variant reaches first, so speed is
//! never reported without the accuracy it buys. `point_to_plane` and `local_planes` are given the
//! target normals / planes (estimated once, outside the timing, as `normals` times); `register`
//! includes estimating the planes it needs.

use std::hint::black_box;
use std::time::Duration;

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use graspsim::cloud::PointCloud;
use graspsim::cloud::normals::{NormalSettings, estimate_local_planes, estimate_normals};
use graspsim::math::Iso3;
use graspsim::register::icp::{
    IcpResult, IcpSettings, icp_point_to_local_planes, icp_point_to_plane, pose_distance, register,
};

// The scene generator shared with the integration tests (their `#[test]` functions compile away
// here, leaving their imports unused).
#[path = "../tests/icp.rs"]
#[allow(dead_code, unused_imports)]
mod icp_tests;
use icp_tests::scene::{Views, tabletop};

/// Rays per sensor: about 103k target and 100k source points.
const WIDTH: usize = 400;
const HEIGHT: usize = 260;

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

fn report(name: &str, views: &Views, result: &IcpResult) {
    let (dt, dr) = pose_distance(&result.transform, &views.truth);
    eprintln!(
        "{name}: error {:.3} mm, {:.4}°; {} iterations, converged {}, rmse {:.3} mm, inliers {:.1} %",
        dt * 1e3,
        dr.to_degrees(),
        result.iterations,
        result.converged,
        result.rmse_m * 1e3,
        result.inlier_fraction * 100.0
    );
}

fn bench(c: &mut Criterion) {
    let views = tabletop(WIDTH, HEIGHT, 1);
    eprintln!(
        "source {} points, target {} points",
        views.source.len(),
        views.target.len()
    );
    let normal_settings = NormalSettings::default();
    let viewpoint = Some(views.target_viewpoint);
    let normals = estimate_normals(&views.target, &normal_settings, viewpoint);
    let planes = estimate_local_planes(&views.target, &normal_settings, viewpoint);
    let settings = IcpSettings::default();
    let id = Iso3::identity();
    let mut target_cloud = PointCloud::from_points(views.target.clone());
    target_cloud.viewpoint = viewpoint;
    let source_cloud = PointCloud::from_points(views.source.clone());
    let to_plane = || icp_point_to_plane(&views.source, &views.target, &normals, &id, &settings);
    let to_local_planes = || icp_point_to_local_planes(&views.source, &views.target, &planes, &id, &settings);
    let registered = || register(&source_cloud, &target_cloud, &id, &settings);
    report("point_to_plane", &views, &to_plane().expect("ICP runs"));
    report("local_planes", &views, &to_local_planes().expect("ICP runs"));
    report("register", &views, &registered().expect("ICP runs"));

    let mut group = c.benchmark_group("icp");
    group
        .sample_size(20)
        .sampling_mode(SamplingMode::Flat)
        .measurement_time(Duration::from_secs(8));
    for threads in [1, 2] {
        let pool = pool(threads);
        group.bench_function(format!("point_to_plane_100k/threads={threads}"), |b| {
            b.iter(|| pool.install(|| black_box(to_plane())))
        });
        group.bench_function(format!("local_planes_100k/threads={threads}"), |b| {
            b.iter(|| pool.install(|| black_box(to_local_planes())))
        });
        group.bench_function(format!("normals_100k/threads={threads}"), |b| {
            b.iter(|| {
                pool.install(|| black_box(estimate_normals(&views.target, &normal_settings, viewpoint)))
            })
        });
        group.bench_function(format!("register_100k/threads={threads}"), |b| {
            b.iter(|| pool.install(|| black_box(registered())))
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

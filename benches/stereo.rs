//! Dense stereo timings at the simulated camera's size (640x480, 64 disparities), on ONE core:
//! every benchmark runs inside a one-thread rayon pool, so the parallel rows run sequentially.
//! Budget: rectification + matching <= ~120 ms per frame on one core (the stereo step, rendering
//! included, must stay <= 150 ms).

use criterion::{Criterion, criterion_group, criterion_main};
use graspsim::math::Iso3;
use graspsim::sensor::stereo::{SgmPaths, SgmSettings, StereoPipeline, StereoRig, compute_disparity};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use std::time::Duration;

/// A smooth random texture (bilinear value noise with 3-pixel cells) and the same texture shifted
/// by 10 pixels: a pair with structure like a rendered textured scene.
fn texture_pair(width: usize, height: usize) -> (Vec<u8>, Vec<u8>) {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let (cw, ch) = (width / 3 + 8, height / 3 + 2);
    let cells: Vec<f64> = (0..cw * ch).map(|_| rng.random_range(30.0..220.0)).collect();
    let sample = |x: f64, y: f64| -> u8 {
        let (cx, cy) = (x / 3.0, y / 3.0);
        let (i, j) = (cx.floor() as usize, cy.floor() as usize);
        let (fx, fy) = (cx - i as f64, cy - j as f64);
        let c = |a: usize, b: usize| cells[b * cw + a];
        let top = c(i, j) * (1.0 - fx) + c(i + 1, j) * fx;
        let bottom = c(i, j + 1) * (1.0 - fx) + c(i + 1, j + 1) * fx;
        (top * (1.0 - fy) + bottom * fy) as u8
    };
    let left = (0..width * height)
        .map(|p| sample((p % width) as f64 + 10.0, (p / width) as f64))
        .collect();
    let right = (0..width * height)
        .map(|p| sample((p % width) as f64, (p / width) as f64))
        .collect();
    (left, right)
}

fn stereo(c: &mut Criterion) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("one-thread pool");
    let rig = StereoRig::default();
    let (w, h) = (rig.intrinsics.width, rig.intrinsics.height);
    let (left, right) = texture_pair(w, h);
    let rgb = |g: &[u8]| -> Vec<u8> { g.iter().flat_map(|&v| [v, v, v]).collect() };
    let (left_rgb, right_rgb) = (rgb(&left), rgb(&right));
    let mut group = c.benchmark_group("stereo_640x480_64d_1core");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6));

    for (name, paths) in [
        ("rectify_and_sgm_8paths", SgmPaths::Eight),
        ("rectify_and_sgm_4paths", SgmPaths::Four),
    ] {
        let mut pipe = StereoPipeline::new(
            rig.clone(),
            SgmSettings {
                paths,
                ..Default::default()
            },
        )
        .expect("pipeline");
        group.bench_function(name, |b| {
            pool.install(|| b.iter(|| black_box(pipe.match_gray(&left, &right))))
        });
    }
    let pipe = StereoPipeline::new(rig.clone(), SgmSettings::default()).expect("pipeline");
    group.bench_function("rectify_pair", |b| {
        pool.install(|| b.iter(|| black_box(pipe.rectify_gray(&left, &right))))
    });
    let (rl, rr) = pipe.rectify_gray(&left, &right).expect("rectified");
    group.bench_function("sgm_one_shot_with_allocation", |b| {
        pool.install(|| {
            b.iter(|| {
                black_box(compute_disparity(
                    &rl.data,
                    &rr.data,
                    w,
                    h,
                    &SgmSettings::default(),
                ))
            })
        })
    });
    let mut pipe = StereoPipeline::new(rig.clone(), SgmSettings::default()).expect("pipeline");
    group.bench_function("rgb_pair_to_coloured_cloud", |b| {
        pool.install(|| b.iter(|| black_box(pipe.process(&left_rgb, &right_rgb, &Iso3::identity(), 3.0))))
    });
    group.finish();
}

criterion_group!(benches, stereo);
criterion_main!(benches);

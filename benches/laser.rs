//! Sensor speed: one laser scan of ~300k rays (on a synthetic scene and on paper scene s12, whose
//! Cappy has a label band), the rendering of the stereo pair at 640x480, the cost of a new
//! renderer (why renderers are cached per thread), and the image noise.
//!
//! Targets (one core): a scan ≤ 50 ms; the stereo step (render two views + noise + grey +
//! matching) ≤ 150 ms.
//!
//! Every benchmark runs twice: `wall/...` measures wall-clock time (criterion's default), and
//! `cpu/...` the CPU time the whole process spent (all threads, including Mesa llvmpipe's
//! render threads), read from `/proc/self/task/*/schedstat`. On a shared machine the CPU time is
//! the better estimate of the one-core cost; on a quiet one the two agree for single-threaded
//! work.

use criterion::measurement::{Measurement, ValueFormatter};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use graspsim::exec::settle::settled_data;
use graspsim::math::Point3;
use graspsim::sensor::acquire::{SensorSettings, lab_laser};
use graspsim::sensor::laser::{LaserScanner, RayFilter, scan};
use graspsim::sensor::noise::add_image_noise;
use graspsim::sensor::stereo::render::{ViewRenderer, render_views, to_gray};
use graspsim::world::optics::SurfaceOptics;
use graspsim::world::{Models, Scene, default_models_dir};
use mujoco_rs::prelude::{MjData, MjModel, MjtObjBase};

/// Two objects (a box and a cylinder) on the blue table, a robot arm of eight capsules in
/// group 1 (not seen by the laser) beside it, and the stereo pair 1 m from the table centre
/// at −4° and +4° about the vertical.
fn scene() -> String {
    let mut arm = String::new();
    for i in 0..8 {
        let z = 0.1 + 0.08 * f64::from(i);
        arm.push_str(&format!(
            r#"<geom type="capsule" size="0.04" fromto="-0.6 0.5 {z} -0.55 0.45 {}" group="1" rgba="0.6 0.6 0.6 1"/>"#,
            z + 0.07
        ));
    }
    let camera = |name: &str, deg: f64| {
        let a = deg.to_radians();
        let (x, y) = (-0.8 * a.cos(), -0.8 * a.sin());
        // Looking at the table centre from 0.6 m up: forward = (−x, −y, −0.6) normalised.
        let (fx, fy, fz) = (-x, -y, -0.6f64);
        let n = (fx * fx + fy * fy + fz * fz).sqrt();
        let (fx, fy, fz) = (fx / n, fy / n, fz / n);
        // Camera x (image right) is forward × up; camera y (image up) is x × forward.
        let (rx, ry) = (fy, -fx);
        let rn = (rx * rx + ry * ry).sqrt();
        let (rx, ry) = (rx / rn, ry / rn);
        let (ux, uy, uz) = (ry * fz, -rx * fz, rx * fy - ry * fx);
        format!(r#"<camera name="{name}" pos="{x} {y} 0.6" xyaxes="{rx} {ry} 0 {ux} {uy} {uz}" fovy="45"/>"#)
    };
    format!(
        r#"<mujoco>
  <visual>
    <quality offsamples="0"/><global offwidth="640" offheight="480"/>
    <headlight ambient="0.2 0.2 0.2" diffuse="0.3 0.3 0.3" specular="0 0 0"/>
  </visual>
  <worldbody>
    <light pos="0 0 2" dir="0 0 -1" castshadow="false" diffuse="0.5 0.5 0.5" specular="0 0 0"/>
    <geom name="table" type="box" size="0.5 0.4 0.01" pos="0 0 -0.01" rgba="0.1 0.2 0.8 1"/>
    {arm}
    <body name="box" pos="0.05 -0.1 0.06" euler="0 0 20"><freejoint/>
      <geom name="box" type="box" size="0.04 0.03 0.06" rgba="0.9 0.1 0.1 1" group="2"/></body>
    <body name="can" pos="0.0 0.12 0.07"><freejoint/>
      <geom name="can" type="cylinder" size="0.035 0.07" rgba="0.9 0.9 0.9 1" group="2"/></body>
    {}
    {}
  </worldbody>
</mujoco>"#,
        camera("stereo_left", -4.0),
        camera("stereo_right", 4.0)
    )
}

fn optics(model: &MjModel) -> Vec<SurfaceOptics> {
    let mut o = vec![SurfaceOptics::ROBOT; model.ngeom() as usize];
    let set = |o: &mut Vec<SurfaceOptics>, name: &str, v: SurfaceOptics| {
        if let Some(id) = model.name_to_id(MjtObjBase::mjOBJ_GEOM, name) {
            o[id] = v;
        }
    };
    set(&mut o, "table", SurfaceOptics::INVISIBLE_TO_LASER);
    let matte = SurfaceOptics {
        red_reflectance: 0.7,
        specularity: 0.0,
        specular_lobe_deg: 0.0,
        transparency: 0.0,
        label: None,
    };
    set(&mut o, "box", matte);
    set(
        &mut o,
        "can",
        SurfaceOptics {
            specularity: 0.6,
            specular_lobe_deg: 8.0,
            ..matte
        },
    );
    o
}

/// CPU time of all threads of this process, nanoseconds (Linux `schedstat`).
struct CpuTime;

fn process_cpu_ns() -> u64 {
    let tasks = std::fs::read_dir("/proc/self/task").expect("CPU-time benchmarks need Linux /proc");
    tasks
        .filter_map(|t| std::fs::read_to_string(t.ok()?.path().join("schedstat")).ok())
        .filter_map(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .sum()
}

struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, typical_ns: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = if typical_ns < 1e3 {
            (1.0, "ns cpu")
        } else if typical_ns < 1e6 {
            (1e-3, "µs cpu")
        } else if typical_ns < 1e9 {
            (1e-6, "ms cpu")
        } else {
            (1e-9, "s cpu")
        };
        values.iter_mut().for_each(|v| *v *= factor);
        unit
    }

    fn scale_throughputs(&self, _typical: f64, throughput: &Throughput, values: &mut [f64]) -> &'static str {
        let per = match *throughput {
            Throughput::Bytes(n)
            | Throughput::BytesDecimal(n)
            | Throughput::Elements(n)
            | Throughput::Bits(n) => n as f64,
        };
        values.iter_mut().for_each(|v| *v = per * 1e9 / *v);
        "elem/s cpu"
    }

    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

impl Measurement for CpuTime {
    type Intermediate = u64;
    type Value = f64;

    fn start(&self) -> u64 {
        process_cpu_ns()
    }
    fn end(&self, start: u64) -> f64 {
        process_cpu_ns().saturating_sub(start) as f64
    }
    fn add(&self, a: &f64, b: &f64) -> f64 {
        a + b
    }
    fn zero(&self) -> f64 {
        0.0
    }
    fn to_f64(&self, v: &f64) -> f64 {
        *v
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

fn benches<M: Measurement>(c: &mut Criterion<M>, name: &str) {
    let model = MjModel::from_xml_string(&scene()).expect("bench scene compiles");
    let mut data = MjData::new(&model);
    data.forward();
    let optics = optics(&model);

    // The default 601 x 501 grid (301 101 rays at 0.1°), re-aimed at the table.
    let mut scanner = LaserScanner::default();
    let corners: Vec<Point3> = [(-0.5, -0.4), (0.5, -0.4), (-0.5, 0.4), (0.5, 0.4)]
        .iter()
        .flat_map(|&(x, y)| [Point3::new(x, y, 0.0), Point3::new(x, y, 0.25)])
        .collect();
    scanner
        .fit_window(&corners, 0.5)
        .expect("table in front of the scanner");
    // The step that puts about 300k rays over the window.
    let step = ((scanner.pan_range_deg.1 - scanner.pan_range_deg.0)
        * (scanner.tilt_range_deg.1 - scanner.tilt_range_deg.0)
        / 300_000.0)
        .sqrt();
    scanner.pan_step_deg = step;
    scanner.tilt_step_deg = step;
    let rays = scanner.ray_count();
    let (w, h) = scanner.grid_shape();
    println!("{name}: laser grid {w}x{h} = {rays} rays at {step:.4}° over the table");
    let filter = RayFilter::default();
    let s = scan(&mut data, &optics, &scanner, &filter, 1).expect("scan");
    println!("{name}: laser stats {:?}", s.stats);

    // Paper scene s12 (Cappy, with its label band, beside Manner) as the lab scans it: the
    // shipped models, the objects settled, the lab's scanner and detection model.
    let models = Models::load(&default_models_dir()).expect("shipped models");
    let scene_path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/paper/s12.toml");
    let paper = Scene::load(&scene_path, &models.library, &models.world).expect("paper scene");
    let compiled = models.compile(&paper).expect("paper scene compiles");
    let home = graspsim::exec::robot_trial::TrialSettings::default().home_q;
    let mut paper_data = settled_data(&compiled, &home, 0.3).expect("settles");
    let lab = lab_laser(&models, &SensorSettings::default()).expect("lab scanner");
    let p = scan(&mut paper_data, &compiled.optics, &lab, &filter, 1).expect("scan");
    println!(
        "{name}: paper scene s12: {} rays, laser stats {:?}",
        lab.ray_count(),
        p.stats
    );

    let mut group = c.benchmark_group(name);
    group.sample_size(20);
    group.bench_function(format!("laser_scan_{rays}_rays"), |b| {
        b.iter(|| scan(&mut data, &optics, &scanner, &filter, 1).expect("scan"))
    });
    group.bench_function(format!("laser_scan_paper_s12_{}_rays", lab.ray_count()), |b| {
        b.iter(|| scan(&mut paper_data, &compiled.optics, &lab, &filter, 1).expect("scan"))
    });

    let cams = ["stereo_left", "stereo_right"];
    let views = render_views(&mut data, &cams, 640, 480).unwrap_or_else(|e| panic!("render: {e}"));
    group.bench_function("render_two_views_640x480_cached", |b| {
        b.iter(|| render_views(&mut data, &cams, 640, 480).expect("render"))
    });
    let mut rgb = views[0].rgb.clone();
    group.bench_function("image_noise_640x480_rgb", |b| {
        b.iter(|| add_image_noise(&mut rgb, 2.0, 7))
    });
    group.bench_function("to_gray_640x480", |b| b.iter(|| to_gray(&views[0].rgb)));
    group.sample_size(10);
    group.bench_function("new_renderer_and_first_view_640x480", |b| {
        b.iter(|| {
            let mut r = ViewRenderer::new(640, 480).expect("size");
            r.render_named(&mut data, &cams[..1]).expect("render")
        })
    });
    group.finish();
}

fn wall(c: &mut Criterion) {
    benches(c, "wall");
}

fn cpu(c: &mut Criterion<CpuTime>) {
    benches(c, "cpu");
}

criterion_group!(wall_benches, wall);
criterion_group! {
    name = cpu_benches;
    config = Criterion::default().with_measurement(CpuTime);
    targets = cpu
}
criterion_main!(wall_benches, cpu_benches);

//! Hostile but fair use (issue 17): inputs that must not hang, exhaust memory or be accepted
//! wrongly, and two processes on one results directory. Every case that could hang is run as a
//! child process killed after a bound, so a regression fails instead of blocking the suite.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

use graspsim::cloud::PointCloud;
use graspsim::io::{Encoding, pcd, ply};
use graspsim::math::Point3;
mod common;
use common::cli::{graspsim_within, refused, stderr};
use common::root;

use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

/// graspsim in `cwd`, failing the test when it still runs after 60 s.
fn graspsim(args: &[&str], cwd: &Path) -> Output {
    common::cli::graspsim_limited(args, cwd, &[], Duration::from_secs(60))
}

fn cloud(n: usize) -> PointCloud {
    PointCloud::from_points((0..n).map(|i| Point3::new(i as f64 * 0.01, 0.0, 0.5)).collect())
}

#[test]
fn a_fifo_a_device_and_a_directory_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let fifo = d.join("pipe.pcd");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    std::os::unix::fs::symlink("/dev/zero", d.join("zero.pcd")).unwrap();
    std::fs::create_dir(d.join("folder.ply")).unwrap();
    for (name, kind) in [
        ("pipe.pcd", "a FIFO"),
        ("zero.pcd", "a character device"),
        ("folder.ply", "a directory"),
    ] {
        let o = graspsim_within(&["plan", name], d, &[], Duration::from_secs(20))
            .unwrap_or_else(|| panic!("plan {name} hung"));
        refused(&o, &[name, "a regular file", kind]);
    }
}

#[test]
fn an_input_over_the_size_limit_is_refused_with_its_size() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    graspsim::io::write_cloud(&d.join("c.pcd"), &cloud(2000), Encoding::Binary).unwrap();
    let size = std::fs::metadata(d.join("c.pcd")).unwrap().len();
    let o = graspsim_within(
        &["plan", "c.pcd"],
        d,
        &[("GRASPSIM_MAX_INPUT_BYTES", "10000")],
        Duration::from_secs(20),
    )
    .expect("no hang");
    refused(
        &o,
        &["c.pcd", "at most 10000 bytes", &format!("found {size} bytes")],
    );
    let o = graspsim_within(
        &["plan", "c.pcd"],
        d,
        &[("GRASPSIM_MAX_INPUT_BYTES", "lots")],
        Duration::from_secs(20),
    )
    .expect("no hang");
    refused(&o, &["GRASPSIM_MAX_INPUT_BYTES", "`lots`"]);
}

#[test]
fn more_points_than_declared_is_an_error_in_every_format() {
    let p = Path::new("t");
    let c = cloud(5);
    for encoding in [Encoding::Ascii, Encoding::Binary] {
        // PCD: the same cloud with one more point's worth of data after the declared ones.
        let mut a = Vec::new();
        pcd::write_pcd(&mut a, &c, encoding).unwrap();
        assert!(pcd::parse_pcd(&a, p).is_ok());
        let mut more = a.clone();
        more.extend_from_slice(match encoding {
            Encoding::Ascii => b"0.06 0 0.5\n",
            Encoding::Binary => &[0u8; 12],
        });
        let e = pcd::parse_pcd(&more, p).unwrap_err().to_string();
        assert!(e.contains("t:") && e.contains("more"), "PCD {encoding:?}: {e}");

        // PLY.
        let mut a = Vec::new();
        ply::write_ply(&mut a, &c, encoding).unwrap();
        assert!(ply::parse_ply(&a, p).is_ok());
        let mut more = a.clone();
        more.extend_from_slice(match encoding {
            Encoding::Ascii => b"0.06 0 0.5\n",
            Encoding::Binary => &[0u8; 12],
        });
        let e = ply::parse_ply(&more, p).unwrap_err().to_string();
        assert!(e.contains("trailing data"), "PLY {encoding:?}: {e}");
    }
}

/// A campaign of two points trials (one scene with two objects, laser, paper planner).
fn two_trial_campaign(d: &Path) {
    let spec = format!(
        "name = \"two\"\nseed = 3\nscenes = [\"{}\"]\n[points]\nmodalities = [\"laser\"]\nplanners = [\"paper\"]\n",
        root().join("scenes/paper/s06.toml").display()
    );
    std::fs::write(d.join("two.toml"), spec).unwrap();
}

#[test]
fn a_hundred_thousand_threads_on_two_trials_start_only_two() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_trial_campaign(d);
    let o = graspsim_within(
        &[
            "campaign",
            "--campaign",
            "two.toml",
            "--out",
            "res",
            "--threads",
            "100000",
        ],
        d,
        &[],
        Duration::from_secs(120),
    )
    .expect("campaign --threads 100000 on 2 trials still running after 120 s");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("on 2 threads"), "{}", stderr(&o));
    assert_eq!(
        graspsim::campaign::runner::worker_threads(100_000, 1_000_000),
        256
    );
    assert_eq!(graspsim::campaign::runner::worker_threads(3, 0), 1);
}

#[test]
fn a_locked_results_directory_is_refused_naming_its_holder() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_trial_campaign(d);
    std::fs::create_dir(d.join("res")).unwrap();
    let lock = graspsim::campaign::runner::DirLock::acquire(&d.join("res")).unwrap();
    let me = format!("process {}", std::process::id());
    assert!(graspsim::campaign::runner::DirLock::acquire(&d.join("res")).is_err());
    for args in [
        &["campaign", "--campaign", "two.toml", "--out", "res"][..],
        &["campaign", "--campaign", "two.toml", "--out", "res", "--resume"],
        &["report", "res"],
    ] {
        let o = graspsim_within(args, d, &[], Duration::from_secs(30)).expect("refused at once");
        refused(&o, &[".graspsim.lock", &me]);
    }
    drop(lock);
    // Released with its holder: the next one gets it.
    drop(graspsim::campaign::runner::DirLock::acquire(&d.join("res")).unwrap());
}

#[test]
fn existing_results_need_resume_or_force_and_report_refuses_duplicates() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_trial_campaign(d);
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            "two.toml",
            "--out",
            "res",
            "--threads",
            "2",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let trials = d.join("res/trials.csv");
    let before = std::fs::read_to_string(&trials).unwrap();
    let o = graspsim(&["campaign", "--campaign", "two.toml", "--out", "res"], d);
    refused(&o, &["trials.csv", "--resume", "--force"]);
    assert_eq!(
        std::fs::read_to_string(&trials).unwrap(),
        before,
        "left as it was"
    );
    let o = graspsim(
        &["campaign", "--campaign", "two.toml", "--out", "res", "--force"],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let no_tmp = std::fs::read_dir(d.join("res"))
        .unwrap()
        .all(|e| !e.unwrap().file_name().to_string_lossy().ends_with(".tmp"));
    assert!(no_tmp, "no temporary file left behind");

    // A row appended twice: refused, naming both lines.
    let text = std::fs::read_to_string(&trials).unwrap();
    let last = text.lines().last().unwrap().to_string();
    std::fs::write(&trials, format!("{text}{last}\n")).unwrap();
    let o = graspsim(&["report", "res"], d);
    refused(&o, &["trials.csv", "line 4", "first at line 3"]);
    // A torn last line: the report goes on and says what it left out.
    std::fs::write(&trials, format!("{text}{}", &last[..last.len() / 2])).unwrap();
    let o = graspsim(&["report", "res"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("incomplete last line"), "{}", stderr(&o));
}

#[test]
fn every_real_cloud_in_the_test_data_still_reads() {
    let data = common::real_data("");
    let mut stack = vec![data];
    let mut read = 0;
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if graspsim::io::CloudFormat::from_path(&path).is_ok() {
                let options = graspsim::io::ReadOptions {
                    drop_non_finite: true,
                };
                graspsim::io::read_cloud_with(&path, &options)
                    .unwrap_or_else(|e| panic!("a real cloud is refused: {e}"));
                read += 1;
            }
        }
    }
    assert_eq!(read, 13, "the 5 HAF and 8 OSD clouds of tests/data/real");
}

#[test]
fn mujoco_warnings_reach_the_caller_and_no_log_file_is_written() {
    let log = root().join("MUJOCO_LOG.TXT");
    let existed = log.exists();
    graspsim::world::mjlog::install();
    let _ = graspsim::world::mjlog::take_warnings();
    let scene = graspsim::world::mjcf::MjcfScene {
        xml: r#"<mujoco><worldbody><body pos="0 0 nan"><freejoint/><geom type="sphere" size="0.1"/></body></worldbody></mujoco>"#
            .into(),
        assets: Vec::new(),
    };
    let model = graspsim::world::load_mjcf(&scene);
    let warnings = graspsim::world::mjlog::take_warnings();
    assert!(
        warnings.iter().any(|w| w.to_lowercase().contains("nan")),
        "loaded: {:?}, warnings {warnings:?}",
        model.is_ok()
    );
    assert!(existed || !log.exists(), "MuJoCo wrote {}", log.display());
}

/// The child half of the next test: the MJCF of a real scene (s06 with the shipped models) with a
/// NaN put into the laser's origin, loaded through graspsim's MuJoCo handler. No models or scene
/// file can carry that NaN any more (validation refuses it up front, tests/validation.rs), so it
/// goes straight into the MJCF, which is the last place graspsim hands to MuJoCo. Run by that test
/// as a child process in an empty folder; ignored otherwise.
#[test]
#[ignore = "run as a child process by a_scene_with_a_nan_gives_mujocos_warning_on_stderr_and_no_log_file"]
fn nan_scene_child() {
    let models = graspsim::world::Models::load_default().unwrap();
    let scene = graspsim::world::Scene::load(
        &root().join("scenes/paper/s06.toml"),
        &models.library,
        &models.world,
    )
    .unwrap();
    let mut mjcf = models.scene_mjcf(&scene).unwrap();
    let site = "<site name=\"laser_origin\" pos=\"";
    let at = mjcf
        .xml
        .find(site)
        .expect("the scene has the laser's origin site")
        + site.len();
    let end = at + mjcf.xml[at..].find('"').unwrap();
    let mut pos: Vec<String> = mjcf.xml[at..end].split(' ').map(str::to_string).collect();
    pos[2] = "nan".into();
    mjcf.xml.replace_range(at..end, &pos.join(" "));
    let _ = graspsim::world::load_mjcf(&mjcf);
}

#[test]
fn a_scene_with_a_nan_gives_mujocos_warning_on_stderr_and_no_log_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let o = common::output_within(
        Command::new(std::env::current_exe().unwrap())
            .args([
                "nan_scene_child",
                "--exact",
                "--ignored",
                "--nocapture",
                "--test-threads=1",
            ])
            .current_dir(d),
        Duration::from_secs(60),
    )
    .expect("the child ends within 60 s");
    let e = stderr(&o);
    assert!(o.status.success(), "{e}\n{}", String::from_utf8_lossy(&o.stdout));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("1 passed"),
        "the child ran: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(
        e.contains("MuJoCo warning") && e.to_lowercase().contains("nan"),
        "{e}"
    );
    assert!(!d.join("MUJOCO_LOG.TXT").exists(), "MuJoCo wrote its log file");
    assert!(!e.contains("panicked"), "{e}");
}

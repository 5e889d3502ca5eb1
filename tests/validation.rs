//! Up-front validation (issue 17 item 1): a campaign, the models and the scene files are checked
//! whole before the first trial runs. Every bad input exits 2 naming the file, the dotted field
//! and what was expected, and leaves no `trials.csv` behind; nothing is found out by a crashed row.
//! Every command runs as a child process killed after a bound, so a regression (a campaign that
//! expands a billion trials, a hang) fails instead of blocking the suite.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;
use common::{copy_tree, root};

use graspsim::campaign::{CampaignSpec, MAX_TRIALS, SceneRef, expand, expand_checked};
use graspsim::world::Models;
use graspsim::{Error, Result};
use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

/// Runs graspsim in `cwd`, failing the test when it still runs after `limit`.
fn graspsim_within(args: &[&str], cwd: &Path, limit: Duration) -> Output {
    common::cli::graspsim_limited(args, cwd, &[], limit)
}

/// Asserts a clear refusal: exit 2, every one of `words` in stderr, no panic, no crashed trial.
fn refused(o: &Output, words: &[&str]) -> String {
    let e = common::cli::refused(o, words);
    assert!(!e.contains("crashed"), "{e}");
    e
}

/// `graspsim [--models MODELS] campaign --campaign CAMPAIGN --out DIR/out [extra...]`, refused
/// with `words` in a few seconds and without writing a trial.
fn campaign_refused(
    dir: &Path,
    models: Option<&Path>,
    campaign: &str,
    extra: &[&str],
    words: &[&str],
) -> String {
    let path = dir.join("c.toml");
    std::fs::write(&path, campaign).unwrap();
    let out = dir.join("out");
    let mut args: Vec<String> = Vec::new();
    if let Some(m) = models {
        args.extend(["--models".into(), m.display().to_string()]);
    }
    args.extend([
        "campaign".into(),
        "--campaign".into(),
        path.display().to_string(),
        "--out".into(),
        out.display().to_string(),
    ]);
    args.extend(extra.iter().map(|s| s.to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = graspsim_within(&args, dir, Duration::from_secs(30));
    let e = refused(&o, words);
    assert!(!out.join("trials.csv").exists(), "a trial ran: {e}");
    e
}

/// A campaign of the real scene s06 (two objects), grasp points from the laser, followed by `more`.
fn s06_campaign(name: &str, more: &str) -> String {
    s06_campaign_toml(&format!("{name:?}"), more)
}

/// As [`s06_campaign`] with the name written as the TOML string `name`.
fn s06_campaign_toml(name: &str, more: &str) -> String {
    format!(
        "name = {name}\nseed = 3\nscenes = [{:?}]\n[points]\nmodalities = [\"laser\"]\n{more}",
        root().join("scenes/paper/s06.toml").display().to_string()
    )
}

#[test]
fn unknown_planners_objects_and_notes_are_refused_before_a_trial() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    campaign_refused(
        d,
        None,
        &s06_campaign("c", "planners = [\"foo\"]\n"),
        &[],
        &["c.toml", "`points.planners`", "`foo`", "[planners.foo]"],
    );
    campaign_refused(
        d,
        None,
        &s06_campaign("c", "[planners.ext]\ncommand = []\n"),
        &[],
        &["c.toml", "`planners.ext.command`"],
    );
    let random = "name = \"r\"\nseed = 1\n[points]\nmodalities = [\"laser\"]\n[random]\n\
                  objects = [\"Dextro\", \"Nope\"]\nplacements_per_object = 1\n";
    campaign_refused(
        d,
        None,
        random,
        &[],
        &["c.toml", "`random.objects[1]`", "`Nope`", "Dextro"],
    );
    for (bad, words) in [
        ("yaw_deg = [125.0, 55.0]", "lo <= hi"),
        ("yaw_deg = [-200.0, 55.0]", "-180"),
        ("yaw_deg = [nan, 55.0]", "finite"),
        ("x_m = [0.1, 0.0]", "lo < hi"),
        ("y_m = [-3.0, 0.1]", "placement region"),
    ] {
        let field = if bad.starts_with("yaw") {
            "`random.yaw_deg`"
        } else {
            &format!("`random.{}`", &bad[..3])
        };
        campaign_refused(
            d,
            None,
            &format!(
                "name = \"r\"\nseed = 1\n[points]\nmodalities = [\"laser\"]\n[random]\n\
                 objects = [\"Dextro\", \"Yippi\"]\nplacements_per_object = 1\n{bad}\n"
            ),
            &[],
            &["c.toml", field, words],
        );
    }
    campaign_refused(
        d,
        None,
        &s06_campaign("c", "[notes]\nExotic = \"fine\"\nZzz = \"no such object\"\n"),
        &[],
        &["c.toml", "`notes.Zzz`", "`Zzz`"],
    );
    campaign_refused(
        d,
        None,
        &s06_campaign("c", "[notes]\n\"../x\" = \"not a name\"\n"),
        &[],
        &["`notes.../x`", "object name"],
    );
}

#[test]
fn a_campaign_name_is_a_plain_file_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("a/b");
    std::fs::create_dir_all(&d).unwrap();
    for name in [
        "\"../../x\"",
        "\"/tmp/graspsim-validation-abs\"",
        "\"a/b\"",
        "\"\"",
        "\"..\"",
        "\"x\\u0000y\"",
        "\"x\\ty\"",
    ] {
        let spec = s06_campaign_toml(name, "");
        let path = d.join("c.toml");
        std::fs::write(&path, &spec).unwrap();
        // Without --out, so the default `results/<name>` would be used.
        let o = graspsim_within(
            &["campaign", "--campaign", path.to_str().unwrap()],
            &d,
            Duration::from_secs(30),
        );
        refused(&o, &["c.toml", "`name`", "plain file name"]);
        assert!(!dir.path().join("x").exists() && !d.join("results").exists());
    }
    assert!(!Path::new("/tmp/graspsim-validation-abs").exists());
    // The same rule for a name set by --set, checked after the override is applied.
    campaign_refused(
        &d,
        None,
        &s06_campaign("fine", ""),
        &["--set", "campaign.name=../../y"],
        &["`name`", "plain file name", "after --set campaign.name=../../y"],
    );
}

#[test]
fn one_scene_file_under_two_spellings_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let s06 = root().join("scenes/paper/s06.toml");
    let other = root().join("scenes/paper/../paper/./s06.toml");
    let link = d.join("link.toml");
    std::os::unix::fs::symlink(&s06, &link).unwrap();
    for second in [other, link] {
        let spec = format!(
            "name = \"dup\"\nseed = 1\nscenes = [{:?}, {:?}]\n[points]\nmodalities = [\"laser\"]\n",
            s06.display().to_string(),
            second.display().to_string()
        );
        campaign_refused(
            d,
            None,
            &spec,
            &[],
            &["c.toml", "`scenes[1]`", "same file as scenes[0]"],
        );
    }
}

#[test]
fn duplicate_scenes_are_found_without_the_files_too() {
    // The library check works on paths that do not exist (yet): spelled twice, still one file.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c.toml");
    std::fs::write(
        &path,
        "name = \"c\"\nseed = 1\nscenes = [\"sub/a.toml\", \"sub/../sub/./a.toml\"]\n[robot]\n",
    )
    .unwrap();
    let spec = CampaignSpec::load(&path).unwrap();
    let fake = |_: &Path| -> Result<Vec<String>> { Ok(vec!["X".into()]) };
    let err = expand(&spec, &path, &fake).unwrap_err().to_string();
    assert!(err.contains("`scenes[1]`") && err.contains("same file"), "{err}");
}

#[test]
fn huge_counts_are_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let started = Instant::now();
    campaign_refused(
        d,
        None,
        &s06_campaign("c", "repetitions = 4294967295\n"),
        &[],
        &["`points.repetitions`", "4294967295", &MAX_TRIALS.to_string()],
    );
    let random = |per: u64, reps: u64| {
        format!(
            "name = \"r\"\nseed = 1\n[points]\nmodalities = [\"laser\", \"stereo\", \"both\"]\n\
             repetitions = {reps}\n[random]\nobjects = [\"Dextro\", \"Yippi\"]\nplacements_per_object = {per}\n"
        )
    };
    campaign_refused(
        d,
        None,
        &random(4294967295, 1),
        &[],
        &["`random.placements_per_object`", "4294967295"],
    );
    // Each count within the bound, their product not: 2 objects x 1000 placements x 3 modalities
    // x 1000 repetitions = 6 million trials.
    campaign_refused(
        d,
        None,
        &random(1000, 1000),
        &[],
        &["`random.placements_per_object`", "at least 6000000"],
    );
    // A billion repetitions reached by an override is checked after it is applied.
    campaign_refused(
        d,
        None,
        &s06_campaign("c", ""),
        &["--set", "campaign.points.repetitions=1000000000"],
        &["`points.repetitions`", "1000000000"],
    );
    assert!(
        started.elapsed() < Duration::from_secs(60),
        "{:?}",
        started.elapsed()
    );
}

/// A copy of `models/` in `dir/models` with `old` replaced by `new` (once) in the file `file`.
fn poisoned_models(dir: &Path, file: &str, old: &str, new: &str) -> PathBuf {
    let models = dir.join("models");
    if models.exists() {
        std::fs::remove_dir_all(&models).unwrap();
    }
    copy_tree(&root().join("models"), &models);
    let path = models.join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    let poisoned = text.replacen(old, new, 1);
    assert_ne!(poisoned, text, "{file} holds `{old}`");
    std::fs::write(&path, poisoned).unwrap();
    models
}

#[test]
fn every_models_file_kind_refuses_nan_and_infinities_naming_file_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases: &[(&str, &str, &str, &[&str])] = &[
        (
            "world.toml",
            "position_m = [-0.55, 0.02, 0.52]",
            "position_m = [-0.55, 0.02, nan]",
            &["`laser.position_m[2]`", "expected a finite number, found NaN"],
        ),
        (
            "world.toml",
            "bad_translation_sigma_mm = 3.5",
            "bad_translation_sigma_mm = nan",
            &[
                "`stereo.calibration_error.bad_translation_sigma_mm`",
                "expected a finite number >= 0, found NaN",
            ],
        ),
        (
            "world.toml",
            "rgb = [0.08, 0.18, 0.65]",
            "rgb = [0.08, inf, 0.65]",
            &["`table.rgb[1]`", "found inf"],
        ),
        (
            "world.toml",
            "specular = 0.1",
            "specular = 1.5",
            &["`table.specular`", "[0, 1]", "found 1.5"],
        ),
        (
            "world.toml",
            "base_position_m = [0.03, 0.40, 0.0]",
            "base_position_m = [nan, 0.40, 0.0]",
            &["`arm.base_position_m[0]`", "NaN"],
        ),
        (
            "world.toml",
            "base_yaw_deg = -90.0",
            "base_yaw_deg = -inf",
            &["`arm.base_yaw_deg`", "found -inf"],
        ),
        (
            "world.toml",
            "look_at_m = [0.03, 0.02, 0.04]",
            "look_at_m = [nan, 0.02, 0.04]",
            &["`figure_camera.look_at_m[0]`", "NaN"],
        ),
        (
            "world.toml",
            "look_at_m = [0.03, -0.02, 0.04]",
            "look_at_m = [-0.55, -0.02, 0.0]",
            &["`stereo.look_at_m`", "straight above or below"],
        ),
        (
            "world.toml",
            "detection_spread_ln = 0.3",
            "detection_spread_ln = nan",
            &["`laser.detection_spread_ln`", "NaN"],
        ),
        (
            "grippers/ottobock_calliper.toml",
            "finger_friction = 1.1",
            "finger_friction = nan",
            &["ottobock_calliper.toml", "`finger_friction`", "NaN"],
        ),
        (
            "grippers/ottobock_calliper.urdf",
            "<box size=\"0.08 0.13 0.07\"/>",
            "<box size=\"0.08 -0.13 0.07\"/>",
            &[
                "ottobock_calliper.urdf",
                "link `palm`.collision[0].geometry",
                "found -0.13",
            ],
        ),
        (
            "objects/dextro.toml",
            "mass_kg = 0.052",
            "mass_kg = nan",
            &["dextro.toml", "`mass_kg`", "NaN"],
        ),
        (
            "objects/dextro.toml",
            "rgb = [0.92, 0.90, 0.88]",
            "rgb = [0.92, nan, 0.88]",
            &["dextro.toml", "`appearance.rgb[1]`", "NaN"],
        ),
        (
            "objects/dextro.toml",
            "solref = [0.02, 1.0]",
            "solref = [inf, 1.0]",
            &["dextro.toml", "`contact.solref[0]`", "inf"],
        ),
        (
            "objects/dextro.toml",
            "red_reflectance = 0.75",
            "red_reflectance = nan",
            &["dextro.toml", "`optics.red_reflectance`"],
        ),
        (
            "objects/dextro.toml",
            "size_m = [0.062, 0.024, 0.088]",
            "size_m = [0.062, nan, 0.088]",
            &["dextro.toml", "`shape.size_m[1]`", "NaN"],
        ),
        (
            "objects/dextro.toml",
            "name = \"Dextro\"",
            "name = \"../Dextro\"",
            &["dextro.toml", "`name`", "object name"],
        ),
        (
            "objects/cappy.toml",
            "z_range_m = [0.045, 0.115]",
            "z_range_m = [nan, 0.115]",
            &["cappy.toml", "`optics.label.z_range_m`"],
        ),
        (
            "objects/cappy.toml",
            "height_range_m = [0.03875, 0.12125]",
            "height_range_m = [0.03875, inf]",
            &["cappy.toml", "`optimal_grasp.height_range_m[1]`", "inf"],
        ),
        (
            "arm.urdf",
            "<origin xyz=\"0 0 0.28\" rpy=\"0 0 0\"/>",
            "<origin xyz=\"0 0 nan\" rpy=\"0 0 0\"/>",
            &["arm.urdf", "joint `arm_j2`.origin.xyz[2]", "NaN"],
        ),
        (
            "arm.urdf",
            "<limit lower=\"-2.0944\" upper=\"2.0944\" effort=\"120\"",
            "<limit lower=\"nan\" upper=\"2.0944\" effort=\"120\"",
            &["arm.urdf", "joint `arm_j2`.limit", "lower NaN"],
        ),
    ];
    let scene = root().join("scenes/paper/s06.toml");
    for (file, old, new, words) in cases {
        let models = poisoned_models(d, file, old, new);
        let o = graspsim_within(
            &[
                "--models",
                models.to_str().unwrap(),
                "scene",
                scene.to_str().unwrap(),
                "--mjcf",
                "out/s.xml",
            ],
            d,
            Duration::from_secs(30),
        );
        refused(&o, words);
        assert!(!d.join("out/s.xml").exists(), "{file}: `{new}` was accepted");
        // The campaign checks the same models before its first trial.
        campaign_refused(d, Some(&models), &s06_campaign("c", ""), &[], words);
    }
}

#[test]
fn scene_files_are_checked_when_the_campaign_is_read() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let text = std::fs::read_to_string(root().join("scenes/paper/s06.toml")).unwrap();
    for (old, new, words) in [
        (
            "x_m = 0.060",
            "x_m = nan",
            &["bad.toml", "`objects[0].x_m`", "NaN"][..],
        ),
        (
            "yaw_deg = 100.0",
            "yaw_deg = inf",
            &["`objects[1].yaw_deg`", "inf"][..],
        ),
        (
            "name = \"s06\"",
            "name = \"../s06\"",
            &["bad.toml", "`name`", "plain file name"][..],
        ),
        (
            "name = \"Snickers\"",
            "name = \"Nope\"",
            &["`objects[1].name`", "`Nope`"][..],
        ),
    ] {
        let bad = text.replacen(old, new, 1);
        assert_ne!(bad, text);
        std::fs::write(d.join("bad.toml"), bad).unwrap();
        let spec = "name = \"c\"\nseed = 1\nscenes = [\"bad.toml\"]\n[points]\nmodalities = [\"laser\"]\n";
        campaign_refused(d, None, spec, &[], words);
    }
}

#[test]
fn overrides_are_validated_after_they_are_applied() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spec = s06_campaign("c", "");
    campaign_refused(
        d,
        None,
        &spec,
        &["--set", "world.laser.position_m=[nan,0,0]"],
        &["--set", "`world.laser.position_m`", "finite"],
    );
    campaign_refused(
        d,
        None,
        &spec,
        &["--set", "world.table.rgb=[2,0,0]"],
        &[
            "world.toml",
            "`table.rgb[0]`",
            "found 2",
            "after --set world.table.rgb=[2,0,0]",
        ],
    );
    campaign_refused(
        d,
        None,
        &spec,
        &["--set", "objects.Dextro.appearance.specular+=1"],
        &["dextro.toml", "`appearance.specular`", "found 1.1"],
    );
    campaign_refused(
        d,
        None,
        &spec,
        &["--set", "world.stereo.fovy_deg*=6"],
        &["world.toml", "`stereo.fovy_deg`", "(0, 180)", "found 204"],
    );
}

#[test]
fn the_shipped_campaigns_pass_the_whole_check_and_expand_as_before() {
    let models = Models::load_default().unwrap();
    for name in [
        "paper.toml",
        "random.toml",
        "random_any_yaw.toml",
        "sensitivity.toml",
        "grippers.toml",
    ] {
        let path = root().join("scenes").join(name);
        let spec = CampaignSpec::load(&path).unwrap();
        let checked = expand_checked(&spec, &path, &models).unwrap();
        let scene_objects = |p: &Path| -> Result<Vec<String>> {
            let scene = graspsim::world::Scene::load(p, &models.library, &models.world)?;
            Ok(scene.objects.iter().map(|o| o.spec.name.clone()).collect())
        };
        assert_eq!(checked, expand(&spec, &path, &scene_objects).unwrap(), "{name}");
        assert!(checked.len() as u128 >= spec.least_trials(), "{name}");
    }
    let paper = root().join("scenes/paper.toml");
    let trials = expand_checked(&CampaignSpec::load(&paper).unwrap(), &paper, &models).unwrap();
    assert_eq!(trials.len(), 320);
    let random = root().join("scenes/random.toml");
    let trials = expand_checked(&CampaignSpec::load(&random).unwrap(), &random, &models).unwrap();
    assert!(trials.iter().all(|t| matches!(t.scene, SceneRef::Random { .. })));
}

#[test]
fn a_random_placement_with_no_room_is_refused_up_front() {
    // An 8 cm square region holds Cappy (66 mm across) or Dextro alone, never both with the
    // 15 mm gap: found while the campaign is expanded, not by crashed rows.
    let mut models = Models::load_default().unwrap();
    models.world.placement.x_m = [-0.01, 0.07];
    models.world.placement.y_m = [-0.03, 0.05];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("crowd.toml");
    std::fs::write(
        &path,
        "name = \"crowd\"\nseed = 1\n[robot]\n[random]\nobjects = [\"Cappy\", \"Dextro\"]\n\
         placements_per_object = 2\nneighbours = 1\n",
    )
    .unwrap();
    let spec = CampaignSpec::load(&path).unwrap();
    match expand_checked(&spec, &path, &models) {
        Err(Error::Invalid { field, expected, .. }) => {
            assert_eq!(field, "random");
            assert!(
                expected.contains("fit in the placement region") && expected.contains("room for"),
                "{expected}"
            );
        }
        Ok(t) => panic!("both objects fitted in an 8 cm square in {} trials", t.len()),
        Err(other) => panic!("{other}"),
    }
    // With one object alone (no neighbours) every placement fits.
    let alone = dir.path().join("alone.toml");
    std::fs::write(
        &alone,
        "name = \"alone\"\nseed = 1\n[robot]\n[random]\nobjects = [\"Cappy\", \"Dextro\"]\n\
         placements_per_object = 2\nneighbours = 0\n",
    )
    .unwrap();
    let trials = expand_checked(&CampaignSpec::load(&alone).unwrap(), &alone, &models).unwrap();
    assert_eq!(trials.len(), 4);
}

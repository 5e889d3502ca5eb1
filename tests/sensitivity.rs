//! `--set` overrides and `[sensitivity]` studies, end to end.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) or the graspsim binary

mod common;

use common::cli::{graspsim, stderr};
use common::root;
use graspsim::campaign::CampaignSpec;
use graspsim::overrides::Overrides;
use graspsim::world::{Models, default_models_dir};
use std::path::{Path, PathBuf};

fn set(texts: &[&str]) -> Overrides {
    Overrides::parse(texts).unwrap()
}

#[test]
fn overrides_change_the_loaded_models() {
    let dir = default_models_dir();
    let base = Models::load(&dir).unwrap();
    assert_eq!(
        Models::load_with(&dir, &Overrides::default()).unwrap().gripper,
        base.gripper
    );
    let m = Models::load_with(
        &dir,
        &set(&[
            "gripper.finger_friction*=0.5",
            "gripper.max_opening_m+=0.01",
            "gripper.approach_clearance_m*=2",
            "world.table.friction=0.75",
            "objects.*.mass_kg*=2",
            "objects.Dextro.optics.red_reflectance=0.5",
            "objects.Dextro.mass_kg+=0.001",
        ]),
    )
    .unwrap();
    assert!((m.gripper.finger_friction - base.gripper.finger_friction * 0.5).abs() < 1e-12);
    assert!((m.gripper.max_opening_m - base.gripper.max_opening_m - 0.01).abs() < 1e-12);
    assert!((m.gripper.approach_clearance_m - 2.0 * base.gripper.approach_clearance_m).abs() < 1e-12);
    assert_eq!(m.world.table.friction, 0.75);
    for (name, o) in &m.library.objects {
        let b = &base.library.objects[name];
        // In order: ×2 for every object, then +1 g for Dextro.
        let want = b.mass_kg() * 2.0 + if name == "Dextro" { 0.001 } else { 0.0 };
        assert!((o.mass_kg() - want).abs() < 1e-12, "{name}");
        if name != "Dextro" {
            assert_eq!(o.optics, b.optics, "{name}");
        }
    }
    assert_eq!(m.library.objects["Dextro"].optics.red_reflectance, 0.5);
    // Everything not overridden is as read.
    assert_eq!(m.world.stereo, base.world.stereo);
    assert_eq!(m.gripper.body, base.gripper.body);
    assert_eq!(m.gripper.fingers, base.gripper.fingers);
}

#[test]
fn overrides_change_the_campaign_and_its_judge() {
    let path = root().join("scenes/paper.toml");
    let base = CampaignSpec::load(&path).unwrap();
    assert_eq!(base.judge.range_scale, 1.0);
    let spec = CampaignSpec::load_with(
        &path,
        &set(&[
            "campaign.judge.range_scale*=0.5",
            "campaign.points.repetitions=2",
            "campaign.name=other",
            "gripper.finger_friction*=3",
        ]),
    )
    .unwrap();
    assert_eq!(spec.judge.range_scale, 0.5);
    assert_eq!(spec.points.as_ref().unwrap().repetitions, 2);
    assert_eq!(spec.name, "other");
    assert_eq!(spec.scenes, base.scenes);
    let err = CampaignSpec::load_with(&path, &set(&["campaign.points.repetitions*=0.5"]))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("paper.toml") && err.contains("`campaign.points.repetitions`"),
        "{err}"
    );
}

#[test]
fn set_rejects_unknown_keys_bad_values_and_bad_operators() {
    let dir = tempfile::tempdir().unwrap();
    let campaign = root().join("scenes/paper.toml");
    let campaign = campaign.to_str().unwrap();
    let cases = [
        // (override, key the message must name, file or flag it must name)
        (
            "gripper.palm_depth_mm=0.07",
            "gripper.palm_depth_mm",
            "ottobock_calliper.toml",
        ),
        ("world.stereo.no_such=1", "world.stereo.no_such", "world.toml"),
        ("world.nosection.x=1", "world.nosection.x", "world.toml"),
        ("objects.*.mass_g=1", "objects.*.mass_g", "objects"),
        ("objects.Nobody.mass_kg=1", "objects.Nobody.mass_kg", "objects"),
        ("campaign.judge.range=2", "campaign.judge.range", "paper.toml"),
        (
            "gripper.finger_friction=abc",
            "gripper.finger_friction",
            "ottobock_calliper.toml",
        ),
        (
            "gripper.finger_friction=[1, 2]",
            "gripper.finger_friction",
            "ottobock_calliper.toml",
        ),
        ("gripper.name*=2", "gripper.name", "ottobock_calliper.toml"),
        (
            "gripper.finger_friction*=-1",
            "finger_friction",
            "ottobock_calliper.toml",
        ),
        ("campaign.judge.range_scale=0", "judge.range_scale", "paper.toml"),
        ("gripper.finger_friction=nan", "gripper.finger_friction", "--set"),
        (
            "gripper.finger_friction*=1e400",
            "gripper.finger_friction",
            "--set",
        ),
        ("gripper.finger_friction-=1", "gripper.finger_friction", "--set"),
        ("gripper.finger_friction/=2", "gripper.finger_friction", "--set"),
        ("gripper.finger_friction", "gripper.finger_friction", "--set"),
        ("hand.finger_friction=1", "hand.finger_friction", "--set"),
    ];
    for (text, key, file) in cases {
        let o = graspsim(
            &["campaign", "--campaign", campaign, "--out", "out", "--set", text],
            dir.path(),
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(
            err.contains(&format!("`{key}`")) && err.contains(file) && !err.contains("panicked"),
            "{text}: {err}"
        );
        assert!(!dir.path().join("out/trials.csv").exists(), "{text}: ran trials");
    }
}

/// A campaign over one paper scene (grasp points only, laser and both), one parameter.
fn tiny_study(dir: &Path, parameter: &str) -> PathBuf {
    let scene = root().join("scenes/paper/s01.toml");
    let text = format!(
        "name = \"tiny\"\nseed = 7\nscenes = [{:?}]\n[points]\nmodalities = [\"laser\", \"both\"]\n\
         planners = [\"paper\"]\n[sensitivity]\nparameters = [{parameter}]\n",
        scene.to_str().unwrap()
    );
    let path = dir.join("tiny.toml");
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_sensitivity_campaign_writes_its_table_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = tiny_study(
        d,
        "{ label = \"judge range ×0.1 / ×4\", low = \"campaign.judge.range_scale*=0.1\", \
         high = [\"campaign.judge.range_scale=4\"] }",
    );
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            campaign.to_str().unwrap(),
            "--out",
            "out",
            "--threads",
            "2",
            "--set",
            "gripper.finger_friction*=0.9",
        ],
        d,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.join("out");
    for f in [
        "trials.csv",
        "sensitivity.json",
        "sensitivity.csv",
        "runs/judge-range-0-1-4-low/trials.csv",
        "runs/judge-range-0-1-4-high/report.md",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    let png = std::fs::read(out.join("figures/sensitivity.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");

    let study: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("sensitivity.json")).unwrap()).unwrap();
    let p = &study["parameters"][0];
    assert_eq!(p["label"], "judge range ×0.1 / ×4");
    assert_eq!(
        p["high"]["overrides"],
        serde_json::json!(["gripper.finger_friction*=0.9", "campaign.judge.range_scale=4"])
    );
    let n = |run: &serde_json::Value, key: &str| run["rates"][key]["n"].as_u64().unwrap();
    let k = |run: &serde_json::Value, key: &str| run["rates"][key]["k"].as_u64().unwrap();
    for key in ["table2.overall.laser", "table2.overall.both"] {
        assert_eq!(n(&study["base"], key), 2, "{key}");
        // A wider judge range passes at least what a narrower one does.
        assert!(k(&p["low"], key) <= k(&study["base"], key), "{key}");
        assert!(k(&study["base"], key) <= k(&p["high"], key), "{key}");
    }
    assert!(study["base"]["rates"].get("table3.overall").is_none());
    // The runs' own records of their overrides.
    let run: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("runs/judge-range-0-1-4-low/run.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        run["overrides"],
        serde_json::json!(["gripper.finger_friction*=0.9", "campaign.judge.range_scale*=0.1"])
    );

    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(report.contains("## Sensitivity"), "{report}");
    assert!(report.contains("### Table 2 laser") && report.contains("### Table 2 both"));
    assert!(report.contains("| judge range ×0.1 / ×4 | "));
    assert!(report.contains("figures/sensitivity.png"));
    assert!(report.contains("overrides: --set 'gripper.finger_friction*=0.9'"));
    let csv = std::fs::read_to_string(out.join("sensitivity.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 3 * 2, "{csv}");

    // `graspsim report` rebuilds the same section from the files.
    let o = graspsim(&["report", "out"], d);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(out.join("report.md")).unwrap(), report);
}

#[test]
fn a_bad_sensitivity_override_fails_before_any_trial() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let campaign = tiny_study(
        d,
        "{ label = \"friction\", low = \"gripper.finger_friction*=0.7\", high = \"gripper.no_such*=1.3\" }",
    );
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            campaign.to_str().unwrap(),
            "--out",
            "out",
        ],
        d,
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`gripper.no_such`") && err.contains("friction"),
        "{err}"
    );
    assert!(!d.join("out/trials.csv").exists());
}

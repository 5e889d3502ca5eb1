//! Plans are bit-identical to the committed golden digests (tests/data/plan_digests.json), so a
//! restructuring of the code (module moves, renames, new settings with their old defaults) can be
//! shown not to change a single planned value.
//!
//! Compared, plan by plan:
//! - **paper**: every scene of the paper campaign (scenes/paper.toml, 20 scenes) × laser, stereo,
//!   both × the campaign's planners (`paper`, `centroid_axis`): the clouds are the campaign's own
//!   (its [`TrialRunner`] senses them with the campaign's seeds) and the planner settings are the
//!   campaign's per modality ([`planner_for`]); 120 plans.
//! - **haf**: every real cloud of tests/data/real/haf_grasping (5 PCD files), planned as
//!   `graspsim plan` plans it (non-finite points dropped, default planner settings, the shipped
//!   gripper); 5 plans.
//!
//! Each plan is the serde serialisation of its `GraspPlan` without `timings_ms` (the only field
//! allowed to differ between runs), plus the per-point segmentation labels of its input cloud
//! (`labels`, from `plan_with_segments`). Every leaf is written exactly (serde_json writes an f64
//! as its shortest round-trip decimal, so two values print the same only when their bits are the
//! same) and hashed with 64-bit FNV-1a, per field group (`objects.0.grasp`, `front_end.removed`,
//! `table.normal`, `labels`, ...) and over the whole plan. On a mismatch the test names each plan
//! that changed and its first differing field group (with the new value).
//!
//! Cost: about 42 CPU seconds in all (sensing 60 clouds dominates; each paper plan is made twice,
//! by `plan` and by `plan_with_segments`), about 25 s on two idle cores; 107-203 s measured on
//! two cores shared with five other builds.
//!
//! Only `mod paper` needs the simulator (world, sensor, campaign): it and its one call are built
//! with the `sim` feature; without it the HAF plans are compared. Regenerating keeps the sections
//! that were not computed.
//!
//! Regenerate the golden file (only on purpose, saying why in the commit):
//! `UPDATE_PLAN_DIGESTS=1 cargo test --release --test plans_identical`.

mod common;

use common::root;
use graspsim::grasp::GripperSpec;
use graspsim::grasp::plan::GraspPlan;
use graspsim::grasp::planner::planner_by_name;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Field group → FNV-1a digest (hex) of its leaves.
type Fields = BTreeMap<String, String>;

fn golden_path() -> PathBuf {
    root().join("tests/data/plan_digests.json")
}

/// The golden file: section → plan name → `{digest, fields}`.
fn read_golden() -> Result<BTreeMap<String, BTreeMap<String, Value>>, String> {
    let text =
        std::fs::read_to_string(golden_path()).map_err(|e| format!("{}: {e}", golden_path().display()))?;
    serde_json::from_str(&text).map_err(|e| format!("{}: {e}", golden_path().display()))
}

fn models_dir() -> PathBuf {
    root().join("models")
}

/// 64-bit FNV-1a.
fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The field group of a leaf path: at most two components (three under `objects`: the object's
/// index and its field), cut before an array index other than the object's.
fn group_of(path: &[String]) -> String {
    let limit = if path.first().is_some_and(|p| p == "objects") {
        3
    } else {
        2
    };
    let mut key: Vec<&str> = Vec::new();
    for (i, c) in path.iter().enumerate() {
        let index = c.parse::<usize>().is_ok();
        if key.len() >= limit || (index && !(i == 1 && key == ["objects"])) {
            break;
        }
        key.push(c);
    }
    if key.is_empty() {
        "(root)".into()
    } else {
        key.join(".")
    }
}

/// Every leaf of `v` as (path, exact text): numbers in serde_json's shortest round-trip form.
fn leaves(v: &Value, path: &mut Vec<String>, out: &mut Vec<(Vec<String>, String)>) {
    match v {
        Value::Object(map) => {
            // Sorted, so the digest does not depend on the map's order.
            let mut keys: Vec<&String> = map.keys().collect();
            keys.sort();
            for k in keys {
                path.push(k.clone());
                leaves(&map[k], path, out);
                path.pop();
            }
        }
        Value::Array(items) => {
            if items.is_empty() {
                out.push((path.clone(), "[]".into()));
            }
            for (i, item) in items.iter().enumerate() {
                path.push(i.to_string());
                leaves(item, path, out);
                path.pop();
            }
        }
        leaf => out.push((path.clone(), leaf.to_string())),
    }
}

/// The canonical form of a plan: a digest per field group (see the module doc).
fn plan_fields(plan: &GraspPlan, labels: Option<&[u32]>) -> Fields {
    let mut value = serde_json::to_value(plan).expect("a plan serialises");
    value
        .as_object_mut()
        .expect("a plan is a JSON object")
        .remove("timings_ms");
    fields_of(&value, labels)
}

fn fields_of(value: &Value, labels: Option<&[u32]>) -> Fields {
    let mut all = Vec::new();
    leaves(value, &mut Vec::new(), &mut all);
    let mut text: BTreeMap<String, String> = BTreeMap::new();
    for (path, leaf) in all {
        let t = text.entry(group_of(&path)).or_default();
        t.push_str(&path.join("."));
        t.push('=');
        t.push_str(&leaf);
        t.push(';');
    }
    let mut fields: Fields = text
        .into_iter()
        .map(|(k, t)| (k, format!("{:016x}", fnv1a(t.as_bytes()))))
        .collect();
    if let Some(labels) = labels {
        let bytes: Vec<u8> = labels.iter().flat_map(|l| l.to_le_bytes()).collect();
        fields.insert("labels".into(), format!("{:016x}", fnv1a(&bytes)));
    }
    fields
}

/// The digest of the whole plan: over its field groups and their digests, in order.
fn plan_digest(fields: &Fields) -> String {
    let text: String = fields.iter().map(|(k, d)| format!("{k}={d};")).collect();
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// A plan as the golden file stores it.
fn entry(fields: Fields) -> Value {
    serde_json::json!({ "digest": plan_digest(&fields), "fields": fields })
}

/// The golden file's text: a section per kind of plan, one line per plan (short diffs).
fn golden_text(sections: &BTreeMap<String, BTreeMap<String, Value>>) -> String {
    let mut text = String::from("{\n");
    for (i, (section, plans)) in sections.iter().enumerate() {
        text.push_str(&format!("  {}: {{\n", Value::from(section.as_str())));
        for (j, (name, plan)) in plans.iter().enumerate() {
            let comma = if j + 1 < plans.len() { "," } else { "" };
            text.push_str(&format!("    {}: {plan}{comma}\n", Value::from(name.as_str())));
        }
        text.push_str(if i + 1 < sections.len() { "  },\n" } else { "  }\n" });
    }
    text + "}\n"
}

/// The first field group whose digest differs between `golden` and `now` (present in one only
/// counts), with a description.
fn first_difference(golden: &Value, now: &Value) -> Option<String> {
    let field_map = |v: &Value| -> Fields {
        v["fields"]
            .as_object()
            .map(|m| {
                m.iter()
                    .map(|(k, d)| (k.clone(), d.as_str().unwrap_or_default().to_string()))
                    .collect()
            })
            .unwrap_or_default()
    };
    let (g, n) = (field_map(golden), field_map(now));
    let mut keys: Vec<&String> = g.keys().chain(n.keys()).collect();
    keys.sort();
    keys.dedup();
    for k in keys {
        match (g.get(k), n.get(k)) {
            (Some(a), Some(b)) if a == b => {}
            (Some(a), Some(b)) => return Some(format!("`{k}` (digest {a} → {b})")),
            (Some(_), None) => return Some(format!("`{k}` is gone")),
            (None, _) => return Some(format!("`{k}` is new")),
        }
    }
    (golden["digest"] != now["digest"]).then(|| "the overall digest".to_string())
}

/// The real HAF clouds' plans as `graspsim plan` makes them, file name → fields.
fn haf_plans(gripper: &GripperSpec) -> BTreeMap<String, Fields> {
    let dir = root().join("tests/data/real/haf_grasping");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "pcd"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 5, "{files:?}");
    files.iter().map(|p| (name_of(p), haf_plan(p, gripper))).collect()
}

fn name_of(p: &Path) -> String {
    p.file_name().unwrap().to_string_lossy().into_owned()
}

fn haf_plan(path: &Path, gripper: &GripperSpec) -> Fields {
    let cloud = graspsim::io::read_cloud_with(
        path,
        &graspsim::io::ReadOptions {
            drop_non_finite: true,
        },
    )
    .unwrap();
    let planner = planner_by_name("paper", Default::default()).expect("the paper planner");
    let (plan, segments) = planner.plan_with_segments(&cloud, gripper).unwrap();
    let labels = segments.map(|s| s.labels(&cloud));
    plan_fields(&plan, labels.as_deref())
}

/// The part that needs the simulator (MuJoCo): the paper campaign's clouds.
#[cfg(feature = "sim")]
mod paper {
    use super::{Fields, entry, first_difference, plan_fields, root};
    use graspsim::campaign::trial_runner::{TrialRunner, planner_for};
    use graspsim::campaign::{CampaignSpec, Modality, expand_checked};
    use graspsim::cloud::PointCloud;
    use graspsim::grasp::GripperSpec;
    use graspsim::grasp::plan::GraspPlan;
    use graspsim::grasp::planner::{GraspPlanner, PlanError};
    use graspsim::world::{Models, default_models_dir};
    use std::collections::BTreeMap;
    use std::sync::{Arc, Mutex};

    /// A planner that plans as `inner` does and records each plan and its labels under its modality
    /// and name (one scene per runner, so the key names the plan).
    struct Recording {
        inner: Box<dyn GraspPlanner>,
        key: String,
        out: Arc<Mutex<BTreeMap<String, Fields>>>,
    }

    impl GraspPlanner for Recording {
        fn name(&self) -> &str {
            self.inner.name()
        }

        fn plan(&self, cloud: &PointCloud, gripper: &GripperSpec) -> Result<GraspPlan, PlanError> {
            // The plan the campaign makes (`plan`), and the labels from `plan_with_segments`, whose
            // plan must be the same (a panic here would be swallowed by `prepare`, so a difference
            // becomes a field that the golden plan lacks).
            let plan = self.inner.plan(cloud, gripper)?;
            let (again, segments) = self.inner.plan_with_segments(cloud, gripper)?;
            let labels = segments.map(|s| s.labels(cloud));
            let mut fields = plan_fields(&plan, labels.as_deref());
            if let Some(d) = first_difference(
                &entry(plan_fields(&plan, None)),
                &entry(plan_fields(&again, None)),
            ) {
                fields.insert("plan_with_segments differs from plan".into(), d);
            }
            self.out.lock().unwrap().insert(self.key.clone(), fields);
            Ok(plan)
        }
    }

    /// The paper campaign's plans, `scene/modality/planner` → fields.
    pub fn plans() -> BTreeMap<String, Fields> {
        let models = Models::load(&default_models_dir()).unwrap();
        let models = &models;
        let campaign = root().join("scenes/paper.toml");
        let spec = CampaignSpec::load(&campaign).unwrap();
        let trials = expand_checked(&spec, &campaign, models).unwrap();
        let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
        let mut plans = BTreeMap::new();
        let scenes: std::collections::BTreeSet<String> =
            trials.iter().map(|t| t.scene_name.clone()).collect();
        for scene in scenes {
            let of_scene: Vec<_> = trials
                .iter()
                .filter(|t| t.scene_name == scene && t.repetition == 0)
                .cloned()
                .collect();
            let out = Arc::new(Mutex::new(BTreeMap::new()));
            let sink = out.clone();
            let prefix = scene.clone();
            let runner = TrialRunner::new(models, &of_scene).with_planner_factory(Arc::new(
                move |name: &str, modality: Modality| {
                    let inner = planner_for(name, modality)?;
                    Some(Box::new(Recording {
                        inner,
                        key: format!("{prefix}/{}/{name}", modality.as_str()),
                        out: sink.clone(),
                    }) as Box<dyn GraspPlanner>)
                },
            ));
            runner.prepare(&of_scene, threads);
            let mut recorded = out.lock().unwrap();
            // Every (modality, planner) the campaign plans for this scene was planned.
            let mut expected: Vec<String> = of_scene
                .iter()
                .map(|t| format!("{scene}/{}/{}", t.modality.as_str(), t.planner))
                .collect();
            expected.sort();
            expected.dedup();
            let got: Vec<String> = recorded.keys().cloned().collect();
            assert_eq!(got, expected, "plans of {scene}");
            plans.append(&mut recorded);
        }
        plans
    }
}

#[test]
fn plans_are_bit_identical_to_the_golden_digests() {
    let started = std::time::Instant::now();
    let gripper = GripperSpec::load(&models_dir().join("grippers/ottobock_calliper.toml")).unwrap();
    let mut now = BTreeMap::new();
    now.insert("haf", haf_plans(&gripper));
    #[cfg(feature = "sim")]
    now.insert("paper", paper::plans());
    let now: BTreeMap<&str, BTreeMap<String, Value>> = now
        .into_iter()
        .map(|(section, plans)| (section, plans.into_iter().map(|(k, f)| (k, entry(f))).collect()))
        .collect();
    let count: usize = now.values().map(BTreeMap::len).sum();
    eprintln!("{count} plans in {:.1} s", started.elapsed().as_secs_f64());
    if std::env::var_os("UPDATE_PLAN_DIGESTS").is_some() {
        // Sections not computed in this build are kept as they were.
        let mut sections = read_golden().unwrap_or_default();
        for (section, plans) in now {
            sections.insert(section.to_string(), plans);
        }
        std::fs::write(golden_path(), golden_text(&sections)).unwrap();
        eprintln!("wrote {}", golden_path().display());
        return;
    }
    let golden = read_golden().unwrap();
    let mut changed = Vec::new();
    for (section, plans) in &now {
        let Some(old) = golden.get(*section) else {
            changed.push(format!("{section}: no golden section"));
            continue;
        };
        for (name, plan) in plans {
            match old.get(name) {
                None => changed.push(format!("{section}/{name}: new plan (not in the golden file)")),
                Some(g) => {
                    if let Some(d) = first_difference(g, plan) {
                        changed.push(format!("{section}/{name}: first differing field {d}"));
                    }
                }
            }
        }
        for name in old.keys().filter(|k| !plans.contains_key(*k)) {
            changed.push(format!("{section}/{name}: golden plan no longer made"));
        }
    }
    assert!(
        changed.is_empty(),
        "{} of {count} plans differ from {} (regenerate on purpose with \
         UPDATE_PLAN_DIGESTS=1 cargo test --release --test plans_identical):\n{}",
        changed.len(),
        golden_path().display(),
        changed.join("\n")
    );
}

/// The comparison can fail: a change of one bit in one planned value (the first object's centre,
/// one ulp) or one label changes the digest, and the first differing field is named.
#[test]
fn a_one_ulp_change_changes_the_digest_and_is_named() {
    let gripper = GripperSpec::load(&models_dir().join("grippers/ottobock_calliper.toml")).unwrap();
    let path = root().join("tests/data/real/haf_grasping/pcd1.pcd");
    let cloud = graspsim::io::read_cloud_with(
        &path,
        &graspsim::io::ReadOptions {
            drop_non_finite: true,
        },
    )
    .unwrap();
    let planner = planner_by_name("paper", Default::default()).unwrap();
    let (plan, segments) = planner.plan_with_segments(&cloud, &gripper).unwrap();
    let labels = segments.unwrap().labels(&cloud);
    assert!(!plan.objects.is_empty());
    let base = entry(plan_fields(&plan, Some(&labels)));
    assert_eq!(
        first_difference(&base, &entry(plan_fields(&plan, Some(&labels)))),
        None
    );
    // Timings do not count.
    let mut timed = plan.clone();
    timed.timings_ms = Default::default();
    assert_eq!(
        first_difference(&base, &entry(plan_fields(&timed, Some(&labels)))),
        None
    );
    let mut bumped = plan.clone();
    let x = bumped.objects[0].centre.x;
    bumped.objects[0].centre.x = f64::from_bits(x.to_bits() + 1);
    let other = entry(plan_fields(&bumped, Some(&labels)));
    assert_ne!(base["digest"], other["digest"]);
    let d = first_difference(&base, &other).unwrap();
    assert!(d.starts_with("`objects.0.centre`"), "{d}");
    let mut relabelled = labels.clone();
    relabelled[0] ^= 1;
    let d = first_difference(&base, &entry(plan_fields(&plan, Some(&relabelled)))).unwrap();
    assert!(d.starts_with("`labels`"), "{d}");
}

#[test]
fn fnv1a_matches_its_reference_values() {
    // Reference values of the 64-bit FNV-1a test suite (Fowler, Noll, Vo).
    assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a(b"foobar"), 0x8594_4171_f739_67e8);
}

#[test]
fn field_groups_stop_at_array_indices() {
    let p = |s: &str| s.split('.').map(str::to_string).collect::<Vec<_>>();
    assert_eq!(group_of(&p("objects.3.hull.17.0")), "objects.3.hull");
    assert_eq!(group_of(&p("objects.0.grasp.p1.2")), "objects.0.grasp");
    assert_eq!(group_of(&p("table.normal.2")), "table.normal");
    assert_eq!(group_of(&p("front_end.warnings.0")), "front_end.warnings");
    assert_eq!(group_of(&p("front_end.removed.table")), "front_end.removed");
    assert_eq!(group_of(&p("labels")), "labels");
}

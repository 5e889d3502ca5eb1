//! The fingerprint of an experiment: what a campaign's rows depend on besides the code's luck.
//!
//! A [`Fingerprint`] holds the SHA-256 of the campaign file, the SHA-256 of every file of the
//! models directory (objects, world, gripper, the named grippers of `grippers/` that a campaign's
//! `[robot] grippers` may list, arm URDF, meshes: every regular file under it, by its path
//! relative to the directory), the `--set` overrides in order, every `[planners.NAME]`
//! (a variant's settings, an external planner's command, timeout and environment, as written),
//! graspsim's version and git revision (embedded at build time by build.rs; `unknown` without
//! git), and the seed. `run.json` stores it as `fingerprint` (and one copy per part that wrote
//! rows: the first run and every resume, `parts`).
//!
//! [`compare`] says how two fingerprints relate ([`FingerprintMatch`]): the same experiment, the
//! same experiment under another build of graspsim (only the version or revision differ), the
//! same campaign under another configuration (models, overrides, planners or seed), or different
//! campaigns; each [`Difference`] names its [`Part`]. `--resume` and `merge` (each shard against
//! the first) refuse any difference, `report` a part that differs from the folder's fingerprint,
//! `check` and `baseline` anything beyond the build (see docs/reliability.md).

use crate::campaign::spec::{CampaignSpec, PlannerDef};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The git revision graspsim was built from (`git rev-parse HEAD` in build.rs), `unknown` when
/// the build had no git or no repository.
pub const GIT_REVISION: &str = match option_env!("GRASPSIM_GIT_REVISION") {
    Some(r) => r,
    None => "unknown",
};

/// The most files a models directory may hold for the fingerprint (the shipped one holds 13):
/// a bound on the walk, so a models path pointing at `/` fails instead of hashing a disk.
const MAX_MODEL_FILES: usize = 10_000;

/// What one experiment is (see the module docs). Two runs with equal fingerprints ran the same
/// trials under the same configuration with the same code.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Fingerprint {
    /// SHA-256 (lower-case hex) of the campaign file's bytes.
    pub campaign_sha256: String,
    /// SHA-256 of every file of the models directory, by its `/`-separated path relative to it.
    pub models: BTreeMap<String, String>,
    /// Where the models were read from (a directory, or `embedded`); not compared.
    pub models_source: String,
    /// The `--set` overrides as written, in the order applied.
    pub overrides: Vec<String>,
    /// Each `[planners.NAME]` of the campaign as canonical JSON (variant settings, or an external
    /// planner's command as written, timeout and environment).
    pub planners: BTreeMap<String, String>,
    /// graspsim's version (`CARGO_PKG_VERSION`).
    pub version: String,
    /// graspsim's git revision ([`GIT_REVISION`]).
    pub git_revision: String,
    /// The campaign's seed (after `--seed`).
    pub seed: u64,
}

impl Fingerprint {
    /// The fingerprint of running `spec` (loaded from `campaign_path`, with `overrides` applied
    /// and `--seed` set) on the models in `models_dir`.
    ///
    /// # Errors
    /// [`Error::Io`] when the campaign file or a models file cannot be read; [`Error::Invalid`]
    /// when the models directory holds more than 10 000 files.
    pub fn of_campaign(
        campaign_path: &Path,
        spec: &CampaignSpec,
        models_dir: &Path,
        overrides: &[String],
    ) -> Result<Fingerprint> {
        let campaign = crate::error::read_bytes(campaign_path)?;
        Ok(Fingerprint {
            campaign_sha256: sha256_hex(&campaign),
            models: hash_tree(models_dir)?,
            models_source: models_dir.display().to_string(),
            overrides: overrides.to_vec(),
            planners: planner_texts(spec),
            version: env!("CARGO_PKG_VERSION").to_string(),
            git_revision: GIT_REVISION.to_string(),
            seed: spec.seed,
        })
    }

    /// SHA-256 (hex) of the compared parts (everything but [`Fingerprint::models_source`]).
    pub fn digest(&self) -> String {
        let mut compared = self.clone();
        compared.models_source.clear();
        sha256_hex(serde_json::to_string(&compared).unwrap_or_default().as_bytes())
    }
}

/// A part of a fingerprint.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Part {
    /// The campaign file.
    Campaign,
    /// One file of the models directory (its relative path).
    ModelFile(String),
    /// The `--set` overrides.
    Overrides,
    /// One `[planners.NAME]` definition.
    Planner(String),
    /// The seed.
    Seed,
    /// graspsim's version.
    Version,
    /// graspsim's git revision.
    GitRevision,
}

impl Part {
    /// Whether the part is the build of graspsim (version or revision) rather than the experiment.
    pub fn is_build(&self) -> bool {
        matches!(self, Part::Version | Part::GitRevision)
    }
}

impl std::fmt::Display for Part {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Part::Campaign => write!(f, "the campaign file"),
            Part::ModelFile(p) => write!(f, "the models file {p}"),
            Part::Overrides => write!(f, "the --set overrides"),
            Part::Planner(n) => write!(f, "the planner definition [planners.{n}]"),
            Part::Seed => write!(f, "the seed"),
            Part::Version => write!(f, "graspsim's version"),
            Part::GitRevision => write!(f, "graspsim's git revision"),
        }
    }
}

/// One part that differs, with both values (short).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    /// Which part.
    pub part: Part,
    /// Its value on the first side (`absent` when the side lacks it).
    pub first: String,
    /// Its value on the second side.
    pub second: String,
}

impl std::fmt::Display for Difference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} differs ({} vs {})", self.part, self.first, self.second)
    }
}

/// How two experiments relate.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FingerprintMatch {
    /// Every part equal.
    Same,
    /// The same experiment run by another build of graspsim: only the version or git revision
    /// differ (what `check` is for).
    OtherBuild(Vec<Difference>),
    /// The same campaign file under another configuration: models, overrides, planners or seed
    /// differ (and maybe the build).
    SameCampaignOtherConfiguration(Vec<Difference>),
    /// Different campaign files.
    DifferentCampaigns(Vec<Difference>),
    /// A side has no fingerprint (a run.json written before fingerprints, or none); the text
    /// names which.
    Unknown(String),
}

impl FingerprintMatch {
    /// The parts that differ (empty for `Same` and `Unknown`).
    pub fn differences(&self) -> &[Difference] {
        match self {
            FingerprintMatch::OtherBuild(d)
            | FingerprintMatch::SameCampaignOtherConfiguration(d)
            | FingerprintMatch::DifferentCampaigns(d) => d,
            FingerprintMatch::Same | FingerprintMatch::Unknown(_) => &[],
        }
    }

    /// One line: `same experiment`, `same experiment, another build of graspsim`, `same campaign,
    /// other configuration`, `different campaigns` or `unknown experiment`, then the first
    /// differences.
    pub fn describe(&self) -> String {
        let head = match self {
            FingerprintMatch::Same => return "same experiment".into(),
            FingerprintMatch::Unknown(why) => return format!("unknown experiment ({why})"),
            FingerprintMatch::OtherBuild(_) => "same experiment, another build of graspsim",
            FingerprintMatch::SameCampaignOtherConfiguration(_) => "same campaign, other configuration",
            FingerprintMatch::DifferentCampaigns(_) => "different campaigns",
        };
        let d = self.differences();
        let mut text = format!(
            "{head}: {}",
            d.iter()
                .take(3)
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; ")
        );
        if d.len() > 3 {
            text.push_str(&format!(" (and {} more)", d.len() - 3));
        }
        text
    }
}

/// Compares the fingerprints `a` and `b` part by part (see [`FingerprintMatch`]).
pub fn compare(a: &Fingerprint, b: &Fingerprint) -> FingerprintMatch {
    let mut d = Vec::new();
    let short = |s: &str| s.chars().take(12).collect::<String>();
    if a.campaign_sha256 != b.campaign_sha256 {
        d.push(Difference {
            part: Part::Campaign,
            first: format!("sha256 {}", short(&a.campaign_sha256)),
            second: format!("sha256 {}", short(&b.campaign_sha256)),
        });
    }
    let value = |m: &BTreeMap<String, String>, k: &str, hash: bool| {
        m.get(k).map_or_else(
            || "absent".to_string(),
            |v| {
                if hash {
                    format!("sha256 {}", short(v))
                } else {
                    v.clone()
                }
            },
        )
    };
    for key in a
        .models
        .keys()
        .chain(b.models.keys())
        .collect::<std::collections::BTreeSet<_>>()
    {
        if a.models.get(key) != b.models.get(key) {
            d.push(Difference {
                part: Part::ModelFile(key.clone()),
                first: value(&a.models, key, true),
                second: value(&b.models, key, true),
            });
        }
    }
    if a.overrides != b.overrides {
        let list = |o: &[String]| {
            if o.is_empty() {
                "none".to_string()
            } else {
                o.join(" ")
            }
        };
        d.push(Difference {
            part: Part::Overrides,
            first: list(&a.overrides),
            second: list(&b.overrides),
        });
    }
    for key in a
        .planners
        .keys()
        .chain(b.planners.keys())
        .collect::<std::collections::BTreeSet<_>>()
    {
        if a.planners.get(key) != b.planners.get(key) {
            d.push(Difference {
                part: Part::Planner(key.clone()),
                first: value(&a.planners, key, false),
                second: value(&b.planners, key, false),
            });
        }
    }
    if a.seed != b.seed {
        d.push(Difference {
            part: Part::Seed,
            first: a.seed.to_string(),
            second: b.seed.to_string(),
        });
    }
    if a.version != b.version {
        d.push(Difference {
            part: Part::Version,
            first: a.version.clone(),
            second: b.version.clone(),
        });
    }
    if a.git_revision != b.git_revision {
        d.push(Difference {
            part: Part::GitRevision,
            first: short(&a.git_revision),
            second: short(&b.git_revision),
        });
    }
    if d.is_empty() {
        FingerprintMatch::Same
    } else if d[0].part == Part::Campaign {
        FingerprintMatch::DifferentCampaigns(d)
    } else if d.iter().all(|x| x.part.is_build()) {
        FingerprintMatch::OtherBuild(d)
    } else {
        FingerprintMatch::SameCampaignOtherConfiguration(d)
    }
}

/// [`compare`] of two optional fingerprints (`None`: the side named `first_name` or
/// `second_name` has none).
pub fn compare_optional(
    a: Option<&Fingerprint>,
    first_name: &str,
    b: Option<&Fingerprint>,
    second_name: &str,
) -> FingerprintMatch {
    match (a, b) {
        (Some(a), Some(b)) => compare(a, b),
        (None, None) => FingerprintMatch::Unknown(format!(
            "neither {first_name} nor {second_name} records a fingerprint"
        )),
        (None, Some(_)) => FingerprintMatch::Unknown(format!("{first_name} records no fingerprint")),
        (Some(_), None) => FingerprintMatch::Unknown(format!("{second_name} records no fingerprint")),
    }
}

/// The hash of one trial identity that [`planned_trials`] lists: 8 hex digits, the first 32 bits
/// of the SHA-256 of its columns (trial, kind, scene, object, modality, planner, repetition,
/// seed) joined by tabs, then a tab and the gripper where the trial names one (so a trial of a
/// campaign without `[robot] grippers` hashes as it always did).
pub fn trial_id_hash(id: &crate::campaign::record::TrialIdentity) -> String {
    let mut text = format!(
        "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}",
        id.trial,
        id.kind.as_str(),
        id.scene,
        id.object,
        id.modality,
        id.planner,
        id.repetition,
        id.seed
    );
    if let Some(g) = &id.gripper {
        text.push('\t');
        text.push_str(g);
    }
    sha256_hex(text.as_bytes())[..8].to_string()
}

/// The planned trials of a campaign as run.json's `planned_trials`: [`trial_id_hash`] of each, in
/// trial order, concatenated (8 characters per trial).
pub fn planned_trials(trials: &[crate::campaign::spec::TrialSpec]) -> String {
    trials
        .iter()
        .map(|t| trial_id_hash(&crate::campaign::record::TrialIdentity::of_spec(t)))
        .collect()
}

/// Lower-case hex SHA-256 of `bytes`.
pub(crate) fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes).iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 of every regular file under `dir` by its `/`-separated relative path (symbolic links
/// followed as the loaders follow them; hidden files included).
fn hash_tree(dir: &Path) -> Result<BTreeMap<String, String>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let entries = std::fs::read_dir(&d).map_err(|e| Error::io(&d, e))?;
        for entry in entries {
            let path = entry.map_err(|e| Error::io(&d, e))?.path();
            let meta = std::fs::metadata(&path).map_err(|e| Error::io(&path, e))?;
            if meta.is_dir() {
                stack.push(path);
            } else if meta.is_file() {
                if out.len() >= MAX_MODEL_FILES {
                    return Err(Error::invalid(
                        dir,
                        "models",
                        format!("a models directory of at most {MAX_MODEL_FILES} files"),
                    ));
                }
                let bytes = crate::error::read_bytes(&path)?;
                let rel = path
                    .strip_prefix(dir)
                    .unwrap_or(&path)
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect::<Vec<_>>()
                    .join("/");
                out.insert(rel, sha256_hex(&bytes));
            }
        }
    }
    Ok(out)
}

/// Each `[planners.NAME]` of `spec` as canonical JSON.
fn planner_texts(spec: &CampaignSpec) -> BTreeMap<String, String> {
    spec.planners
        .iter()
        .map(|(name, def)| {
            let text = match def {
                PlannerDef::Variant(v) => serde_json::to_string(v),
                PlannerDef::External(e) => serde_json::to_string(e),
            };
            (name.clone(), text.unwrap_or_default())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn print() -> Fingerprint {
        Fingerprint {
            campaign_sha256: "aa".repeat(32),
            models: [("gripper.toml".to_string(), "bb".repeat(32))].into(),
            models_source: "models".into(),
            overrides: vec![],
            planners: BTreeMap::new(),
            version: "0.1.0".into(),
            git_revision: "abc".into(),
            seed: 1,
        }
    }

    #[test]
    fn each_part_is_named_and_classified() {
        let a = print();
        assert_eq!(compare(&a, &a), FingerprintMatch::Same);
        let mut moved = a.clone();
        moved.models_source = "elsewhere".into();
        assert_eq!(compare(&a, &moved), FingerprintMatch::Same);
        assert_eq!(a.digest(), moved.digest());

        let mut b = a.clone();
        b.git_revision = "def".into();
        assert!(matches!(compare(&a, &b), FingerprintMatch::OtherBuild(_)));

        let mut b = a.clone();
        b.models.insert("gripper.toml".into(), "cc".repeat(32));
        let m = compare(&a, &b);
        assert!(
            matches!(m, FingerprintMatch::SameCampaignOtherConfiguration(_)),
            "{m:?}"
        );
        assert_eq!(m.differences()[0].part, Part::ModelFile("gripper.toml".into()));
        assert!(
            m.describe()
                .starts_with("same campaign, other configuration: the models file gripper.toml")
        );

        let mut b = a.clone();
        b.overrides = vec!["gripper.finger_friction*=0.7".into()];
        assert_eq!(compare(&a, &b).differences()[0].part, Part::Overrides);
        let mut b = a.clone();
        b.seed = 2;
        assert_eq!(compare(&a, &b).differences()[0].part, Part::Seed);

        let mut b = a.clone();
        b.campaign_sha256 = "dd".repeat(32);
        b.seed = 3;
        let m = compare(&a, &b);
        assert!(matches!(m, FingerprintMatch::DifferentCampaigns(_)));
        assert!(
            m.describe()
                .starts_with("different campaigns: the campaign file differs")
        );
        assert!(matches!(
            compare_optional(None, "a", Some(&a), "b"),
            FingerprintMatch::Unknown(w) if w == "a records no fingerprint"
        ));
    }

    #[test]
    fn every_gripper_file_of_the_models_folder_is_in_the_fingerprint() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("gripper.toml"), "a").unwrap();
        std::fs::create_dir(dir.path().join("grippers")).unwrap();
        std::fs::write(dir.path().join("grippers/narrow.toml"), "b").unwrap();
        let before = hash_tree(dir.path()).unwrap();
        assert!(before.contains_key("grippers/narrow.toml"), "{before:?}");
        std::fs::write(dir.path().join("grippers/narrow.toml"), "c").unwrap();
        let after = hash_tree(dir.path()).unwrap();
        assert_ne!(before["grippers/narrow.toml"], after["grippers/narrow.toml"]);
        assert_eq!(before["gripper.toml"], after["gripper.toml"]);
    }

    #[test]
    fn a_trial_without_a_gripper_hashes_as_before_and_the_gripper_counts() {
        use crate::campaign::record::TrialIdentity;
        let mut id = TrialIdentity {
            trial: 1,
            kind: crate::campaign::spec::TrialKind::Robot,
            scene: "paper/s01".into(),
            object: "Dextro".into(),
            modality: crate::sensor::Modality::Both,
            planner: "paper".into(),
            gripper: None,
            repetition: 0,
            seed: 9,
        };
        let plain = trial_id_hash(&id);
        assert_eq!(
            plain,
            sha256_hex(b"1\trobot\tpaper/s01\tDextro\tboth\tpaper\t0\t9")[..8]
        );
        id.gripper = Some("wide".into());
        assert_ne!(trial_id_hash(&id), plain);
    }

    #[test]
    fn a_models_directory_is_hashed_by_relative_path() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("objects")).unwrap();
        std::fs::write(dir.path().join("objects/a.toml"), "x = 1").unwrap();
        std::fs::write(dir.path().join("world.toml"), "y = 2").unwrap();
        let h = hash_tree(dir.path()).unwrap();
        assert_eq!(h.keys().collect::<Vec<_>>(), ["objects/a.toml", "world.toml"]);
        assert_eq!(h["world.toml"], sha256_hex(b"y = 2"));
    }
}

//! A campaign's expansion into its stable, ordered list of trials: the trials' types
//! ([`TrialSpec`], [`TrialKind`], [`SceneRef`]), [`expand`] and [`expand_checked`], and the
//! scene names and neighbour draws they use.

use crate::campaign::seed;
use crate::campaign::spec::file::first_duplicate;
use crate::campaign::spec::{CampaignSpec, MAX_TRIALS};
use crate::error::{Error, Result};
use crate::sensor::Modality;
use crate::validate::Check;
use crate::world::scene::PlacementDistribution;
use crate::world::{Models, Scene};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// What a trial measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialKind {
    /// Sense and plan only; the grasp points are judged against the optimal grasp (Table 2).
    GraspPoints,
    /// Sense, plan, and execute lift-and-hold on the simulated robot (Table 3).
    Robot,
}

impl TrialKind {
    /// Both kinds, in expansion order.
    pub const ALL: [TrialKind; 2] = [TrialKind::GraspPoints, TrialKind::Robot];

    /// The snake_case name used in files.
    pub fn as_str(&self) -> &'static str {
        match self {
            TrialKind::GraspPoints => "grasp_points",
            TrialKind::Robot => "robot",
        }
    }
}

impl std::fmt::Display for TrialKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Checks a campaign whole against the models and expands it: `CampaignSpec::check_objects`,
/// every `[robot] grippers` name resolved (`campaign::grippers::check_grippers`), then [`expand`] with every scene file read by [`Scene::load`] (unknown objects, overlaps and
/// placements outside the region are errors), then every random placement drawn once (a target
/// and neighbours that do not fit in the placement region are an error). Nothing is left to be
/// found out by a trial.
///
/// # Errors
/// [`Error::Invalid`] naming the campaign or scene file and the field.
pub fn expand_checked(spec: &CampaignSpec, spec_path: &Path, models: &Models) -> Result<Vec<TrialSpec>> {
    spec.validate(spec_path)?;
    spec.check_objects(spec_path, &models.library)?;
    if let Some(robot) = &spec.robot {
        crate::campaign::grippers::check_grippers(spec_path, models, &robot.grippers)?;
    }
    if let Some(random) = &spec.random {
        random
            .distribution()
            .check(&Check::new(spec_path).at("random"), Some(&models.world))?;
    }
    let scene_objects = |path: &Path| -> Result<Vec<String>> {
        let scene = Scene::load(path, &models.library, &models.world)?;
        Ok(scene.instance_names())
    };
    let trials = expand(spec, spec_path, &scene_objects)?;
    let mut drawn = BTreeSet::new();
    for t in &trials {
        if let SceneRef::Random {
            target,
            neighbours,
            placement_seed,
            distribution,
        } = &t.scene
        {
            if !drawn.insert(t.scene_name.as_str()) {
                continue;
            }
            let mut names = vec![target.clone()];
            names.extend(neighbours.iter().cloned());
            Scene::random(
                &t.scene_name,
                &names,
                *placement_seed,
                distribution,
                &models.library,
                &models.world,
            )
            .map_err(|e| {
                Error::invalid(
                    spec_path,
                    "random",
                    format!(
                        "placements that fit in the placement region; {}: {e}",
                        t.scene_name
                    ),
                )
            })?;
        }
    }
    Ok(trials)
}

/// Where a trial's scene comes from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub enum SceneRef {
    /// An explicit scene file (path resolved against the campaign file's folder).
    File(PathBuf),
    /// A random placement of `target` beside `neighbours`, drawn from `placement_seed`.
    Random {
        /// The object to grasp (object library name).
        target: String,
        /// The other objects on the table (object library names, distinct, never the target).
        neighbours: Vec<String>,
        /// Seed of the placement (positions and yaw angles), derived from the campaign seed.
        placement_seed: u64,
        /// What the placement is drawn from (the campaign's `[random]` yaw range and region).
        distribution: PlacementDistribution,
    },
}

/// One trial: everything the trial closure needs, and the identity written to `trials.csv`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TrialSpec {
    /// Index 0..n in the stable expansion order (the row order of the final `trials.csv`).
    pub trial: usize,
    /// What the trial measures.
    pub kind: TrialKind,
    /// The scene.
    pub scene: SceneRef,
    /// The scene's name, the trial's identity (its seeds derive from it): a scene file's
    /// canonical path relative to the campaign file's canonical folder, `/`-separated, without
    /// `.toml` (`paper/s01`, `../other/s02`; the same whether the campaign names the file
    /// relatively, absolutely or through a link), or `random/<target>/p<NN>` for a random
    /// placement.
    pub scene_name: String,
    /// The target object's name.
    pub object: String,
    /// The sensor data planned on.
    pub modality: Modality,
    /// The planner's name.
    pub planner: String,
    /// Repetition number, 0-based.
    pub repetition: u32,
    /// Sensing seed, shared by every planner, object and kind of (scene, modality, repetition):
    /// see `seed::sensing_seed`.
    pub seed: u64,
    /// Execution seed, shared by every planner: see `seed::execution_seed`.
    pub exec_seed: u64,
    /// Seed of the stereo calibration error, shared by every modality, object, planner and kind
    /// of (scene, repetition): see [`seed::calibration_seed`].
    #[serde(default)]
    pub calibration_seed: u64,
    /// The hand of a robot trial of a campaign that names `[robot] grippers` (its name there);
    /// `None`: the default hand ([`Models::gripper`]), as every grasp-point trial and every
    /// trial of a campaign without `grippers`. The gripper changes neither the seeds nor the
    /// cloud: the trials of one (scene, object, modality, planner, repetition) differ only in
    /// the hand.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gripper: Option<String>,
}

/// One scene instance before it is crossed with modalities, planners and repetitions.
#[derive(Debug, Clone)]
struct SceneInstance {
    scene: SceneRef,
    scene_name: String,
    targets: Vec<String>,
}

/// Expands a campaign into its trials, in a stable order:
/// kind (grasp points, then robot) → scene (the files in listed order, then the random
/// placements by object and placement number) → target object (in the order `scene_objects`
/// returns them) → modality (as listed) → planner (as listed) → gripper (robot trials, as
/// `[robot] grippers` lists them; none without the key) → repetition. Without `grippers` the
/// trials are those of a campaign that never had the key.
///
/// `spec_path` is the campaign file (scene paths are relative to its folder); `scene_objects`
/// returns the object names of a scene file (called once per file, with the resolved path).
///
/// # Errors
/// Whatever `scene_objects` returns; [`Error::Invalid`] when the spec fails
/// [`CampaignSpec::validate`] or a scene has no objects or two objects with the same name.
pub fn expand(
    spec: &CampaignSpec,
    spec_path: &Path,
    scene_objects: &dyn Fn(&Path) -> Result<Vec<String>>,
) -> Result<Vec<TrialSpec>> {
    spec.validate(spec_path)?;
    let instances = scene_instances(spec, spec_path, scene_objects)?;
    let targets: u128 = instances.iter().map(|i| i.targets.len() as u128).sum();
    let total = spec.trials_for_targets(targets);
    if total > u128::from(MAX_TRIALS) {
        return Err(Error::invalid(
            spec_path,
            "scenes",
            format!(
                "a campaign of at most {MAX_TRIALS} trials, found {total} ({targets} scene targets x \
                 modalities x planners x repetitions per section)"
            ),
        ));
    }
    let mut trials = Vec::with_capacity(total as usize);
    for kind in TrialKind::ALL {
        let section = match kind {
            TrialKind::GraspPoints => &spec.points,
            TrialKind::Robot => &spec.robot,
        };
        let Some(section) = section else { continue };
        let grippers: Vec<Option<String>> = if section.grippers.is_empty() {
            vec![None]
        } else {
            section.grippers.iter().cloned().map(Some).collect()
        };
        for instance in &instances {
            for object in &instance.targets {
                for &modality in &section.modalities {
                    for planner in &section.planners {
                        for gripper in &grippers {
                            for repetition in 0..section.repetitions {
                                trials.push(TrialSpec {
                                    trial: trials.len(),
                                    kind,
                                    scene: instance.scene.clone(),
                                    scene_name: instance.scene_name.clone(),
                                    object: object.clone(),
                                    modality,
                                    planner: planner.clone(),
                                    repetition,
                                    seed: seed::sensing_seed(
                                        spec.seed,
                                        &instance.scene_name,
                                        modality.as_str(),
                                        repetition,
                                    ),
                                    exec_seed: seed::execution_seed(
                                        spec.seed,
                                        &instance.scene_name,
                                        object,
                                        modality.as_str(),
                                        repetition,
                                        kind.as_str(),
                                    ),
                                    calibration_seed: seed::calibration_seed(
                                        spec.seed,
                                        &instance.scene_name,
                                        repetition,
                                    ),
                                    gripper: gripper.clone(),
                                });
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(trials)
}

/// The scene files (with their objects) followed by the random placements.
fn scene_instances(
    spec: &CampaignSpec,
    spec_path: &Path,
    scene_objects: &dyn Fn(&Path) -> Result<Vec<String>>,
) -> Result<Vec<SceneInstance>> {
    let base = spec_path.parent().unwrap_or_else(|| Path::new(""));
    let mut instances = Vec::new();
    let mut seen: BTreeMap<PathBuf, usize> = BTreeMap::new();
    for (i, rel) in spec.scenes.iter().enumerate() {
        let path = base.join(rel);
        // Two spellings of one file (`a/../s.toml`, `./s.toml`, a link) are one scene: refused,
        // as it would run twice under two names. A file that does not exist is left to
        // `scene_objects` to report.
        let key = std::fs::canonicalize(&path).unwrap_or_else(|_| lexically_normal(&path));
        if let Some(first) = seen.insert(key.clone(), i) {
            return Err(Error::invalid(
                spec_path,
                format!("scenes[{i}]"),
                format!(
                    "each scene file listed once; `{}` is the same file as scenes[{first}] `{}` ({})",
                    rel.display(),
                    spec.scenes[first].display(),
                    key.display()
                ),
            ));
        }
        let targets = scene_objects(&path)?;
        if targets.is_empty() {
            return Err(Error::invalid(&path, "objects", "at least one object (a target)"));
        }
        if let Some(dup) = first_duplicate(targets.iter().map(String::as_str)) {
            return Err(Error::invalid(
                &path,
                "objects",
                format!("distinct object names, `{dup}` occurs twice"),
            ));
        }
        let scene_name = scene_file_name(&scene_path_in_campaign(&key, base));
        if scene_name.is_empty() {
            return Err(Error::invalid(
                spec_path,
                format!("scenes[{i}]"),
                "a scene file path",
            ));
        }
        instances.push(SceneInstance {
            scene: SceneRef::File(key),
            scene_name,
            targets,
        });
    }
    if let Some(random) = &spec.random {
        for target in &random.objects {
            for placement in 0..random.placements_per_object {
                let neighbours = choose_neighbours(
                    &random.objects,
                    target,
                    random.neighbour_count(),
                    seed::neighbour_seed(spec.seed, target, placement),
                );
                instances.push(SceneInstance {
                    scene: SceneRef::Random {
                        target: target.clone(),
                        neighbours,
                        placement_seed: seed::placement_seed(spec.seed, target, placement),
                        distribution: random.distribution(),
                    },
                    scene_name: random_scene_name(target, placement),
                    targets: vec![target.clone()],
                });
            }
        }
    }
    Ok(instances)
}

/// `path` with `.` components dropped and each `..` taking back the component before it (where
/// there is one), without touching the file system.
fn lexically_normal(path: &Path) -> PathBuf {
    use std::path::Component;
    let mut out = PathBuf::new();
    for c in path.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                if matches!(out.components().next_back(), Some(Component::Normal(_))) {
                    out.pop();
                } else {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// Where a scene file lies seen from the campaign file's folder `base`, whatever spelling the
/// campaign gave it (relative, absolute, through `.`, `..` or a link): `file` (the scene's
/// canonical path) relative to `base`'s canonical path, with `..` for each of `base`'s components
/// it lies outside of. A folder that cannot be canonicalised is taken as written (made absolute
/// from the working directory, lexically normalised).
fn scene_path_in_campaign(file: &Path, base: &Path) -> PathBuf {
    let base = if base.as_os_str().is_empty() {
        Path::new(".")
    } else {
        base
    };
    let base = std::fs::canonicalize(base).unwrap_or_else(|_| {
        lexically_normal(
            &std::env::current_dir()
                .map(|d| d.join(base))
                .unwrap_or_else(|_| base.to_path_buf()),
        )
    });
    let file = if file.is_absolute() {
        file.to_path_buf()
    } else {
        lexically_normal(
            &std::env::current_dir()
                .map(|d| d.join(file))
                .unwrap_or_else(|_| file.to_path_buf()),
        )
    };
    relative_path(&file, &base)
}

/// `path` relative to `base` (both absolute and normal): the components after their common
/// prefix, with one `..` per remaining component of `base`.
fn relative_path(path: &Path, base: &Path) -> PathBuf {
    let (p, b): (Vec<_>, Vec<_>) = (path.components().collect(), base.components().collect());
    let common = p.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &p[common..] {
        out.push(c.as_os_str());
    }
    out
}

/// A scene file's name: its path in the campaign's folder (see `scene_path_in_campaign`),
/// `/`-separated, without `.toml`.
pub(crate) fn scene_file_name(rel: &Path) -> String {
    let joined = rel
        .components()
        .filter_map(|c| match c {
            std::path::Component::Normal(s) => Some(s.to_string_lossy().into_owned()),
            std::path::Component::ParentDir => Some("..".into()),
            _ => None,
        })
        .collect::<Vec<_>>()
        .join("/");
    joined.strip_suffix(".toml").map(str::to_string).unwrap_or(joined)
}

/// A random scene's name: `random/<target>/p<NN>` (placement number, two digits at least).
pub(crate) fn random_scene_name(target: &str, placement: u32) -> String {
    format!("random/{target}/p{placement:02}")
}

/// `count` distinct neighbours for `target`, drawn from `objects` without the target by a
/// partial shuffle with ChaCha8 seeded from `seed` (deterministic for a seed).
pub(crate) fn choose_neighbours(objects: &[String], target: &str, count: usize, seed: u64) -> Vec<String> {
    let mut pool: Vec<&String> = objects.iter().filter(|o| o.as_str() != target).collect();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let take = count.min(pool.len());
    let (chosen, _) = pool.partial_shuffle(&mut rng, take);
    chosen.iter().map(|s| (*s).clone()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scene_names_drop_the_extension() {
        assert_eq!(scene_file_name(Path::new("paper/s01.toml")), "paper/s01");
        assert_eq!(scene_file_name(Path::new("./x.toml")), "x");
        assert_eq!(random_scene_name("Dextro", 3), "random/Dextro/p03");
    }

    #[test]
    fn scene_paths_are_seen_from_the_campaign_folder() {
        assert_eq!(
            relative_path(Path::new("/a/b/paper/s01.toml"), Path::new("/a/b")),
            Path::new("paper/s01.toml")
        );
        assert_eq!(
            relative_path(Path::new("/a/x/s.toml"), Path::new("/a/b/c")),
            Path::new("../../x/s.toml")
        );
    }

    #[test]
    fn neighbours_are_distinct_and_never_the_target() {
        let objects: Vec<String> = ["A", "B", "C", "D"].iter().map(|s| s.to_string()).collect();
        for seed in 0..50 {
            let n = choose_neighbours(&objects, "B", 2, seed);
            assert_eq!(n.len(), 2);
            assert!(!n.contains(&"B".to_string()));
            assert_ne!(n[0], n[1]);
            assert_eq!(n, choose_neighbours(&objects, "B", 2, seed));
        }
    }
}

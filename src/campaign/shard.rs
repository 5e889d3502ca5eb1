//! Shards: a campaign cut into N disjoint parts that separate processes (or machines) run, and
//! `graspsim merge` puts back together.
//!
//! A shard holds **whole scenes**: every trial of a scene (both kinds, every object, modality,
//! planner and repetition) is in the same shard, so no scene is compiled, settled or sensed by two
//! shards and sharding adds no sensing work. The scenes are dealt by a balanced order computed
//! from the campaign alone: heaviest scene first (most trials; ties by first appearance in the
//! expansion), each to the shard with the fewest trials so far (ties: the lowest shard number), the
//! longest-processing-time rule by trial count. The same campaign and N give the same parts on any
//! machine, the parts of any N cover every trial exactly once, and no shard holds more trials than
//! the lightest shard plus the heaviest scene. A stable hash of the scene name would also be
//! deterministic, but with tens of scenes per shard it leaves the shards' sizes up to chance;
//! dealing by size keeps them within one scene of each other. Scene-and-modality groups would allow
//! more shards than scenes, at the price of compiling and settling a scene in several shards; a
//! campaign has more scenes than a cluster has useful shards (see docs/cluster.md), so whole scenes
//! it is.

use crate::campaign::spec::TrialSpec;
use std::collections::BTreeMap;

/// Part `index` of `count` of a campaign (`--shard K/N`, 1 ≤ K ≤ N).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Shard {
    /// K: which part, 1-based.
    pub index: usize,
    /// N: how many parts.
    pub count: usize,
}

/// Why a `--shard` text is not a shard.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("expected K/N with whole numbers 1 <= K <= N (e.g. 2/8), found {found:?}")]
pub struct ShardError {
    /// The text as given.
    pub found: String,
}

/// The most shards a campaign is cut into: far more than any campaign has scenes to fill.
pub const MAX_SHARDS: usize = 100_000;

impl std::str::FromStr for Shard {
    type Err = ShardError;

    /// Parses `K/N`.
    fn from_str(text: &str) -> Result<Self, ShardError> {
        let err = || ShardError {
            found: text.to_string(),
        };
        let (k, n) = text.trim().split_once('/').ok_or_else(err)?;
        let index: usize = k.trim().parse().map_err(|_| err())?;
        let count: usize = n.trim().parse().map_err(|_| err())?;
        if index == 0 || index > count || count > MAX_SHARDS {
            return Err(err());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    /// `K/N`, as `run.json` records it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The shard (1..=`count`) of every scene of `trials` (by scene name), dealt as the module docs
/// say. `count` 0 is taken as 1.
pub fn assign_scenes(trials: &[TrialSpec], count: usize) -> BTreeMap<String, usize> {
    let count = count.max(1);
    // (first appearance, trials) per scene.
    let mut scenes: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for t in trials {
        let next = scenes.len();
        scenes.entry(t.scene_name.as_str()).or_insert((next, 0)).1 += 1;
    }
    let mut order: Vec<(&str, usize, usize)> =
        scenes.into_iter().map(|(s, (first, n))| (s, first, n)).collect();
    order.sort_by(|a, b| b.2.cmp(&a.2).then(a.1.cmp(&b.1)));
    let mut load = vec![0usize; count];
    let mut out = BTreeMap::new();
    for (scene, _, n) in order {
        let (lightest, _) = load
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.cmp(b.1).then(a.0.cmp(&b.0)))
            .unwrap_or((0, &0));
        load[lightest] += n;
        out.insert(scene.to_string(), lightest + 1);
    }
    out
}

/// The trials of `trials` that `shard` runs, in trial order (numbers kept).
pub fn select(trials: &[TrialSpec], shard: Shard) -> Vec<TrialSpec> {
    let owner = assign_scenes(trials, shard.count);
    trials
        .iter()
        .filter(|t| owner.get(&t.scene_name) == Some(&shard.index))
        .cloned()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::spec::{SceneRef, TrialKind};
    use crate::sensor::Modality;

    fn trial(i: usize, scene: &str) -> TrialSpec {
        TrialSpec {
            trial: i,
            kind: TrialKind::GraspPoints,
            scene: SceneRef::File(scene.into()),
            scene_name: scene.into(),
            object: "A".into(),
            modality: Modality::Laser,
            planner: "paper".into(),
            repetition: 0,
            seed: 0,
            exec_seed: 0,
            calibration_seed: 0,
            gripper: None,
        }
    }

    /// Scenes of 1..=9 trials each, the two kinds apart as the expansion puts them.
    fn campaign() -> Vec<TrialSpec> {
        let mut names = Vec::new();
        for (s, n) in (1..=9).enumerate() {
            for _ in 0..n {
                names.push(format!("s{s}"));
            }
        }
        let half = names.len() / 2;
        names.rotate_left(half);
        names.iter().enumerate().map(|(i, s)| trial(i, s)).collect()
    }

    #[test]
    fn shards_parse_and_print_as_k_of_n() {
        assert_eq!("2/8".parse::<Shard>(), Ok(Shard { index: 2, count: 8 }));
        assert_eq!(Shard { index: 3, count: 7 }.to_string(), "3/7");
        for bad in ["0/3", "4/3", "3", "a/3", "1/0", "-1/3", "1/3/4", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn the_shards_of_any_n_cover_every_trial_once_by_whole_scenes() {
        let trials = campaign();
        for n in 1..=12 {
            let mut seen = vec![0; trials.len()];
            let mut sizes = Vec::new();
            for k in 1..=n {
                let part = select(&trials, Shard { index: k, count: n });
                assert!(part.windows(2).all(|w| w[0].trial < w[1].trial));
                for t in &part {
                    seen[t.trial] += 1;
                }
                sizes.push(part.len());
            }
            assert!(seen.iter().all(|&s| s == 1), "n = {n}: {seen:?}");
            // Whole scenes: a scene's trials are in one shard.
            let owner = assign_scenes(&trials, n);
            assert_eq!(owner.len(), 9);
            // Balanced: within the heaviest scene (9 trials) of each other.
            let (lo, hi) = (sizes.iter().min().unwrap(), sizes.iter().max().unwrap());
            assert!(hi - lo <= 9, "n = {n}: {sizes:?}");
        }
        // Two shards of 45 trials: 23 and 22 (9+6+5+2+1 / 8+7+4+3).
        let sizes: Vec<usize> = (1..=2)
            .map(|k| select(&trials, Shard { index: k, count: 2 }).len())
            .collect();
        assert_eq!(sizes, vec![23, 22]);
    }

    #[test]
    fn more_shards_than_scenes_leaves_some_empty() {
        let trials = campaign();
        let empty = (1..=12)
            .filter(|&k| select(&trials, Shard { index: k, count: 12 }).is_empty())
            .count();
        assert_eq!(empty, 3);
    }
}

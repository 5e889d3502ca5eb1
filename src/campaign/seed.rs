//! Stable seeds derived from the campaign seed and a trial's identity.
//!
//! A seed never depends on the trial's index, the thread that runs it or the order of
//! completion, so the same campaign seed gives the same trials on any machine and thread count.
//!
//! # The hash (stable: changing it changes every result, so it is pinned by tests)
//!
//! 1. The key is the list of identity fields, each encoded as UTF-8 and followed by the byte
//!    `0x1F` (ASCII unit separator, which no name contains), so `["ab", "c"]` and `["a", "bc"]`
//!    differ.
//! 2. The key bytes are hashed with 64-bit FNV-1a (offset basis `0xcbf29ce484222325`, prime
//!    `0x100000001b3`).
//! 3. The result is `mix(campaign_seed ^ mix(fnv))`, where `mix` is one step of SplitMix64
//!    (add `0x9e3779b97f4a7c15`, then the SplitMix64 finaliser), so that nearby campaign seeds
//!    and nearby keys give unrelated seeds.
//!
//! # Which identity goes into which seed
//!
//! * `sensing_seed` (the trial's `seed`, used for sensor noise and anything else that shapes
//!   the point cloud) uses the scene, the modality and the repetition only: not the planner, not
//!   the object and not the trial kind. Every planner, every target object of the scene and both
//!   trial kinds (grasp points and robot) of one repetition therefore see the *same* cloud, which
//!   makes the planner comparison paired and fair, and lets a robot trial be compared with the
//!   grasp-points trial on the same data.
//! * `execution_seed` (the trial's `exec_seed`, for randomness during execution) uses the
//!   scene, the object, the modality, the repetition and the kind, again not the planner.
//! * [`calibration_seed`] (the stereo rig's calibration error) uses the scene and the
//!   repetition only: not the modality, so stereo and both see the same calibration.
//! * [`placement_seed`] and `neighbour_seed` make a random scene from the target object and
//!   the placement number.

/// FNV-1a 64-bit offset basis.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
/// FNV-1a 64-bit prime.
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;
/// SplitMix64 increment (the golden ratio in 64-bit fixed point).
const GOLDEN_GAMMA: u64 = 0x9e37_79b9_7f4a_7c15;
/// Separator written after every key field.
const SEPARATOR: u8 = 0x1f;

/// 64-bit FNV-1a hash of `bytes`.
#[cfg(test)]
pub(crate) fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(FNV_OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(FNV_PRIME))
}

/// One step of SplitMix64 on state `x`: the output for state `x + gamma`.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(GOLDEN_GAMMA);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// FNV-1a of the fields, each followed by the separator byte `0x1F`.
pub(crate) fn key_hash(fields: &[&str]) -> u64 {
    let mut h = FNV_OFFSET;
    for field in fields {
        for &b in field.as_bytes().iter().chain(std::iter::once(&SEPARATOR)) {
            h = (h ^ u64::from(b)).wrapping_mul(FNV_PRIME);
        }
    }
    h
}

/// The seed for `fields` under `campaign_seed`: `splitmix64(campaign_seed ^ splitmix64(key_hash))`.
pub fn derive(campaign_seed: u64, fields: &[&str]) -> u64 {
    splitmix64(campaign_seed ^ splitmix64(key_hash(fields)))
}

/// The sensing seed of a trial: from (scene, modality, repetition) only; see the module docs.
pub(crate) fn sensing_seed(campaign_seed: u64, scene: &str, modality: &str, repetition: u32) -> u64 {
    derive(
        campaign_seed,
        &["sense", scene, modality, &repetition.to_string()],
    )
}

/// The execution seed of a trial: from (scene, object, modality, repetition, kind), not the planner.
pub(crate) fn execution_seed(
    campaign_seed: u64,
    scene: &str,
    object: &str,
    modality: &str,
    repetition: u32,
    kind: &str,
) -> u64 {
    derive(
        campaign_seed,
        &["exec", scene, object, modality, &repetition.to_string(), kind],
    )
}

/// The seed of the stereo rig's calibration error in one scene and repetition: from (scene,
/// repetition) only, so the stereo-only and the fused cloud of a repetition, every object, planner
/// and trial kind see the same lab calibration (the paper recorded each scene once and used the
/// laser cloud, the stereo cloud and both from the same recording).
pub fn calibration_seed(campaign_seed: u64, scene: &str, repetition: u32) -> u64 {
    derive(campaign_seed, &["calibration", scene, &repetition.to_string()])
}

/// The seed a random scene's placement is drawn from: from (target object, placement number).
pub fn placement_seed(campaign_seed: u64, target: &str, placement: u32) -> u64 {
    derive(campaign_seed, &["placement", target, &placement.to_string()])
}

/// The seed the neighbours of a random scene are chosen with: from (target object, placement number).
pub(crate) fn neighbour_seed(campaign_seed: u64, target: &str, placement: u32) -> u64 {
    derive(campaign_seed, &["neighbours", target, &placement.to_string()])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_matches_published_vectors() {
        assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
    }

    #[test]
    fn splitmix_matches_reference_first_output() {
        // The reference SplitMix64 generator seeded with 0 first returns 0xe220a8397b1dcdaf.
        assert_eq!(splitmix64(0), 0xe220_a839_7b1d_cdaf);
    }

    #[test]
    fn key_fields_are_separated() {
        assert_ne!(key_hash(&["ab", "c"]), key_hash(&["a", "bc"]));
        assert_eq!(key_hash(&["a"]), fnv1a64(b"a\x1f"));
    }

    #[test]
    fn derived_seeds_are_pinned() {
        // Pinned so that an accidental change of the hash shows up as a failing test.
        assert_eq!(
            sensing_seed(2009, "paper/s01", "laser", 0),
            12_963_510_172_482_681_032
        );
        let s = sensing_seed(2009, "paper/s01", "both", 0);
        assert_eq!(s, derive(2009, &["sense", "paper/s01", "both", "0"]));
        assert_eq!(
            s,
            splitmix64(2009 ^ splitmix64(key_hash(&["sense", "paper/s01", "both", "0"])))
        );
        assert_ne!(s, sensing_seed(2010, "paper/s01", "both", 0));
        assert_ne!(s, sensing_seed(2009, "paper/s01", "both", 1));
        assert_ne!(s, sensing_seed(2009, "paper/s01", "laser", 0));
        assert_ne!(
            execution_seed(2009, "s", "A", "both", 0, "robot"),
            execution_seed(2009, "s", "B", "both", 0, "robot")
        );
        assert_ne!(placement_seed(1, "Dextro", 0), neighbour_seed(1, "Dextro", 0));
    }
}

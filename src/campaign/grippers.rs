//! Grippers by name: the hand a campaign's `[robot] grippers = [...]` entry stands for.
//!
//! A name is the default hand ([`Models::gripper`], the gripper models/world.toml names, with the
//! `--set gripper.` overrides applied) when it is that hand's `name`; any other name is the file
//! `grippers/NAME.toml` of the models folder and the URDF it names
//! ([`GripperSpec::load_named`]), read as it is
//! (overrides apply to the default hand only). Every caller goes through [`resolve_gripper`], so
//! where a name leads is decided in this one place.

use crate::error::{Error, Result};
use crate::grasp::gripper::GripperSpec;
use crate::world::Models;
use std::path::{Path, PathBuf};

/// The folder of the named grippers inside a models folder.
pub(crate) const GRIPPERS_DIR: &str = "grippers";

/// The file of the gripper `name` in `models_dir` (`grippers/NAME.toml`).
fn gripper_file(models_dir: &Path, name: &str) -> PathBuf {
    models_dir.join(GRIPPERS_DIR).join(format!("{name}.toml"))
}

/// The hand called `name`: `default` when `name` is its name, else `grippers/NAME.toml` of
/// `models_dir` and its URDF, read by [`GripperSpec::load_named`].
///
/// # Errors
/// [`Error::Io`] when the file does not exist or cannot be read; [`Error::Invalid`] naming the
/// file and the field when it does not parse or fails its checks.
pub fn resolve_gripper(models_dir: &Path, default: &GripperSpec, name: &str) -> Result<GripperSpec> {
    if name == default.name {
        return Ok(default.clone());
    }
    GripperSpec::load_named(models_dir, name)
}

/// The gripper names `models_dir` offers: the default hand's, then the stems of
/// `grippers/*.toml` in alphabetical order (none when the folder is missing).
pub fn available_grippers(models_dir: &Path, default: &GripperSpec) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(models_dir.join(GRIPPERS_DIR))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let path = e.path();
            (path.extension().is_some_and(|x| x == "toml"))
                .then(|| path.file_stem()?.to_str().map(str::to_string))
                .flatten()
        })
        .filter(|n| *n != default.name)
        .collect();
    names.sort();
    names.insert(0, default.name.clone());
    names
}

/// Checks that every name of `grippers` (the campaign's `[robot] grippers`) resolves, and that
/// each file's `name` is the name it is listed by (a hand reported under another name would mix
/// up the per-gripper tables).
///
/// # Errors
/// [`Error::Invalid`] naming `campaign` (the campaign file), `robot.grippers[i]`, the names
/// that exist and the resolver's own error (the file, the field).
pub(crate) fn check_grippers(campaign: &Path, models: &Models, grippers: &[String]) -> Result<()> {
    for (i, name) in grippers.iter().enumerate() {
        let field = format!("robot.grippers[{i}]");
        let hand = resolve_gripper(&models.dir, &models.gripper, name).map_err(|e| {
            Error::invalid(
                campaign,
                field.clone(),
                format!(
                    "one of the grippers of the models folder ({}), found `{name}`: {e}",
                    available_grippers(&models.dir, &models.gripper).join(", ")
                ),
            )
        })?;
        if hand.name != *name {
            return Err(Error::invalid(
                campaign,
                field,
                format!(
                    "a gripper file whose `name` is `{name}`, found `{}` in {}",
                    hand.name,
                    gripper_file(&models.dir, name).display()
                ),
            ));
        }
    }
    Ok(())
}

/// `models` with its hand replaced by `gripper` (everything else shared by value): what the
/// robot trials of that gripper compile their scenes with.
pub(crate) fn models_with_gripper(models: &Models, gripper: GripperSpec) -> Models {
    Models {
        gripper,
        ..models.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_name_is_the_default_hand_and_others_are_files() {
        let default = GripperSpec::default_hand();
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(
            resolve_gripper(dir.path(), &default, &default.name).unwrap(),
            default
        );
        assert!(resolve_gripper(dir.path(), &default, "nope").is_err());
        std::fs::create_dir(dir.path().join(GRIPPERS_DIR)).unwrap();
        let text = include_str!("../../models/grippers/ottobock_calliper.toml")
            .replace("name = \"ottobock_calliper\"", "name = \"narrow\"")
            .replace("max_opening_m = 0.100", "max_opening_m = 0.050");
        std::fs::write(gripper_file(dir.path(), "narrow"), text).unwrap();
        std::fs::write(
            dir.path().join(GRIPPERS_DIR).join("ottobock_calliper.urdf"),
            include_str!("../../models/grippers/ottobock_calliper.urdf"),
        )
        .unwrap();
        let narrow = resolve_gripper(dir.path(), &default, "narrow").unwrap();
        assert_eq!((narrow.name.as_str(), narrow.max_opening_m), ("narrow", 0.050));
        assert_eq!(
            available_grippers(dir.path(), &default),
            vec![default.name.clone(), "narrow".to_string()]
        );
    }
}

//! The shipped models and the paper campaign, embedded in the binary (build.rs lists every file
//! of `models/`, `scenes/paper.toml` and `scenes/paper/` with `include_bytes!`), so that an
//! installed `graspsim` (or one whose clone moved) finds its data the way installed tools do.
//!
//! Where the models come from ([`find_models`]): `--models DIR`, else the `GRASPSIM_MODELS`
//! environment variable, else the embedded copy. The loaders read directories, so the embedded
//! files are written once into a folder named by their digest under the user's cache
//! (`$XDG_CACHE_HOME/graspsim/`, `~/.cache/graspsim/`, else the system's temporary folder) and
//! checked byte for byte on every use ([`materialise`]). [`export`] writes an editable copy.

use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

include!(concat!(env!("OUT_DIR"), "/shipped.rs"));

/// The environment variable naming a models directory (below `--models`, above the embedded).
pub const MODELS_ENV: &str = "GRASPSIM_MODELS";

/// Which embedded set of files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shipped {
    /// Every file of `models/` (paths relative to it).
    Models,
    /// `paper.toml` and `paper/*.toml` (paths relative to `scenes/`).
    PaperScenes,
}

impl Shipped {
    fn files(self) -> &'static [(&'static str, &'static [u8])] {
        match self {
            Shipped::Models => SHIPPED_MODELS,
            Shipped::PaperScenes => SHIPPED_SCENES,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Shipped::Models => "models",
            Shipped::PaperScenes => "scenes",
        }
    }

    /// SHA-256 (hex, first 16 digits) of the paths and bytes of the set.
    fn digest(self) -> String {
        let mut all = Vec::new();
        for (path, bytes) in self.files() {
            all.extend_from_slice(path.as_bytes());
            all.push(0);
            all.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
            all.extend_from_slice(bytes);
        }
        use sha2::{Digest, Sha256};
        Sha256::digest(&all)
            .iter()
            .take(8)
            .map(|b| format!("{b:02x}"))
            .collect()
    }
}

/// Where the models were found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ModelsSource {
    /// The directory to load them from.
    pub dir: PathBuf,
    /// How it was chosen, for run.json: `--models DIR`, `GRASPSIM_MODELS=DIR` or `embedded
    /// (written to DIR)`.
    pub how: String,
}

/// The models directory: `flag` (`--models`), else `$GRASPSIM_MODELS`, else the embedded copy
/// ([`materialise`]d).
///
/// # Errors
/// [`Error::Invalid`] when `GRASPSIM_MODELS` is set but empty; as [`materialise`].
pub fn find_models(flag: Option<&Path>) -> Result<ModelsSource> {
    if let Some(dir) = flag {
        return Ok(ModelsSource {
            dir: dir.to_path_buf(),
            how: format!("--models {}", dir.display()),
        });
    }
    if let Some(value) = std::env::var_os(MODELS_ENV) {
        if value.is_empty() {
            return Err(Error::invalid(
                Path::new(MODELS_ENV),
                MODELS_ENV,
                "a models directory (or the variable unset for the shipped models), found an empty value",
            ));
        }
        let dir = PathBuf::from(value);
        return Ok(ModelsSource {
            how: format!("{MODELS_ENV}={}", dir.display()),
            dir,
        });
    }
    let dir = materialise(Shipped::Models)?;
    Ok(ModelsSource {
        how: format!("embedded (written to {})", dir.display()),
        dir,
    })
}

/// The folder where the embedded files of `set` are (written there when missing or when a file
/// differs from the embedded bytes): `<cache>/graspsim/<models|scenes>-<digest>/`.
///
/// # Errors
/// [`Error::Io`] when no cache or temporary folder can be written.
pub fn materialise(set: Shipped) -> Result<PathBuf> {
    // The user's cache, else the temporary folder (a read-only home, a sandbox).
    match materialise_in(&cache_base(), set) {
        Ok(dir) => Ok(dir),
        Err(first) => materialise_in(&std::env::temp_dir().join("graspsim-cache"), set).map_err(|_| first),
    }
}

/// [`materialise`] under `base`.
fn materialise_in(base: &Path, set: Shipped) -> Result<PathBuf> {
    let dir = base.join(format!("{}-{}", set.name(), set.digest()));
    if holds_exactly(&dir, set) {
        return Ok(dir);
    }
    std::fs::create_dir_all(base).map_err(|e| Error::io(base, e))?;
    // Written beside, then renamed: a second graspsim never sees a half-written folder.
    let tmp = base.join(format!(
        "{}-{}.{}.tmp",
        set.name(),
        set.digest(),
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&tmp);
    write_files(&tmp, set)?;
    if dir.exists() {
        // A stale or edited copy: replaced by the embedded one.
        let _ = std::fs::remove_dir_all(&dir);
    }
    if std::fs::rename(&tmp, &dir).is_err() {
        let _ = std::fs::remove_dir_all(&tmp);
    }
    if holds_exactly(&dir, set) {
        Ok(dir)
    } else {
        Err(Error::io(
            &dir,
            std::io::Error::other("the embedded files could not be written there"),
        ))
    }
}

/// Writes an editable copy of `set` into `dir` (created; refused when it already holds a file of
/// the set, so that nothing is overwritten). Returns the number of files.
///
/// # Errors
/// [`Error::Invalid`] naming the first existing file; [`Error::Io`] when a file cannot be written.
pub fn export(set: Shipped, dir: &Path) -> Result<usize> {
    if let Some((path, _)) = set.files().iter().find(|(p, _)| dir.join(p).exists()) {
        return Err(Error::invalid(
            dir.join(path),
            "file",
            format!(
                "a folder without the shipped {}, found this file there already",
                set.name()
            ),
        ));
    }
    write_files(dir, set)?;
    Ok(set.files().len())
}

fn write_files(dir: &Path, set: Shipped) -> Result<()> {
    for (rel, bytes) in set.files() {
        let path = dir.join(rel);
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(|e| Error::io(parent, e))?;
        }
        std::fs::write(&path, bytes).map_err(|e| Error::io(&path, e))?;
    }
    Ok(())
}

/// Whether `dir` holds every file of `set` with its embedded bytes, and no other file (an object
/// file added to the cache would be an object of the library).
fn holds_exactly(dir: &Path, set: Shipped) -> bool {
    set.files()
        .iter()
        .all(|(rel, bytes)| std::fs::read(dir.join(rel)).is_ok_and(|b| b == *bytes))
        && count_files(dir, 0) == set.files().len()
}

/// The regular files under `dir` (at most a few levels deep, as the sets are).
fn count_files(dir: &Path, depth: usize) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|e| {
            let p = e.path();
            if p.is_dir() && depth < 8 {
                count_files(&p, depth + 1)
            } else {
                usize::from(p.is_file())
            }
        })
        .sum()
}

/// `$XDG_CACHE_HOME/graspsim`, else `$HOME/.cache/graspsim`, else `<temp>/graspsim-cache`.
fn cache_base() -> PathBuf {
    let non_empty = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty()).map(PathBuf::from);
    if let Some(x) = non_empty("XDG_CACHE_HOME") {
        return x.join("graspsim");
    }
    if let Some(h) = non_empty("HOME") {
        return h.join(".cache").join("graspsim");
    }
    std::env::temp_dir().join("graspsim-cache")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_models_are_the_shipped_ones() {
        let shipped = crate::world::default_models_dir();
        assert!(SHIPPED_MODELS.iter().any(|(p, _)| *p == "world.toml"));
        for (rel, bytes) in SHIPPED_MODELS {
            assert_eq!(std::fs::read(shipped.join(rel)).unwrap(), *bytes, "{rel}");
        }
        assert!(SHIPPED_SCENES.iter().any(|(p, _)| *p == "paper.toml"));
        assert!(SHIPPED_SCENES.iter().any(|(p, _)| *p == "paper/s01.toml"));
    }

    #[test]
    fn an_export_writes_every_file_and_refuses_to_overwrite() {
        let dir = tempfile::tempdir().unwrap();
        let n = export(Shipped::Models, dir.path()).unwrap();
        assert_eq!(n, SHIPPED_MODELS.len());
        assert!(holds_exactly(dir.path(), Shipped::Models));
        let e = export(Shipped::Models, dir.path()).unwrap_err().to_string();
        assert!(e.contains("already"), "{e}");
    }
}

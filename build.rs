//! Provides the MuJoCo 3.17.0 shared library that mujoco-rs links against.
//!
//! Unless `MUJOCO_DYNAMIC_LINK_DIR` names a MuJoCo of the user's own, this script takes
//! `libmujoco.so.3.17.0` out of the pinned PyPI wheel `mujoco==3.17.0` (the wheel is fetched
//! once with `pip download` into a cache directory, its sha256 is checked on every use) and
//! unpacks it into `vendor-mujoco/lib/`, which the committed `vendor-mujoco/mujoco.pc` points at
//! (found by mujoco-rs through `PKG_CONFIG_PATH` from `.cargo/config.toml`). An rpath to that
//! directory is added to every binary, test and benchmark, so nothing needs `LD_LIBRARY_PATH`.
//! Only with the `sim` feature (the default): the planner library built with
//! `--no-default-features` needs no MuJoCo, and this script then does nothing.

use std::env;
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;

const WHEEL_NAME: &str = "mujoco-3.17.0-cp311-cp311-manylinux_2_27_x86_64.manylinux_2_28_x86_64.whl";
const WHEEL_SHA256: &str = "d66928d86a2d1b601bbaa4dc11db50214d17d5301bb8afd84721313b67ff0874";
const LIB_IN_WHEEL: &str = "mujoco/libmujoco.so.3.17.0";
const LIB_NAME: &str = "libmujoco.so.3.17.0";

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=GRASPSIM_MUJOCO_CACHE");
    // Without the `sim` feature nothing links MuJoCo: no download, no rpath.
    if env::var("DOCS_RS").is_ok() || env::var_os("CARGO_FEATURE_SIM").is_none() {
        return;
    }
    if let Ok(dir) = env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
        return;
    }
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let lib_dir = manifest.join("vendor-mujoco").join("lib");
    println!("cargo::rerun-if-changed={}", lib_dir.join(LIB_NAME).display());
    if let Err(message) = provide_library(&lib_dir) {
        panic!(
            "graspsim could not provide MuJoCo 3.17.0: {message}\n\
             Either let the build reach PyPI once (the wheel is cached afterwards), put the wheel \
             {WHEEL_NAME} into the cache directory yourself, or set MUJOCO_DYNAMIC_LINK_DIR to the \
             lib/ directory of a MuJoCo 3.17.0 installation."
        );
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
}

/// Makes sure `lib_dir` holds the library and the `libmujoco.so` link name.
fn provide_library(lib_dir: &Path) -> Result<(), String> {
    let lib = lib_dir.join(LIB_NAME);
    let link = lib_dir.join("libmujoco.so");
    if !lib.is_file() {
        let wheel = cached_wheel()?;
        fs::create_dir_all(lib_dir).map_err(|e| format!("cannot create {}: {e}", lib_dir.display()))?;
        let file = fs::File::open(&wheel).map_err(|e| format!("cannot open {}: {e}", wheel.display()))?;
        let mut archive =
            zip::ZipArchive::new(file).map_err(|e| format!("{} is not a wheel: {e}", wheel.display()))?;
        let mut entry = archive
            .by_name(LIB_IN_WHEEL)
            .map_err(|e| format!("{} lacks {LIB_IN_WHEEL}: {e}", wheel.display()))?;
        let mut bytes = Vec::new();
        entry
            .read_to_end(&mut bytes)
            .map_err(|e| format!("cannot unpack {LIB_IN_WHEEL}: {e}"))?;
        let partial = lib_dir.join(format!("{LIB_NAME}.partial"));
        fs::write(&partial, &bytes).map_err(|e| format!("cannot write {}: {e}", partial.display()))?;
        fs::rename(&partial, &lib).map_err(|e| format!("cannot move {}: {e}", lib.display()))?;
    }
    if fs::symlink_metadata(&link).is_err() {
        std::os::unix::fs::symlink(LIB_NAME, &link)
            .map_err(|e| format!("cannot link {}: {e}", link.display()))?;
    }
    Ok(())
}

/// The wheel in the cache, downloaded by pip when it is not there yet; its sha256 is checked.
fn cached_wheel() -> Result<PathBuf, String> {
    let cache = env::var_os("GRASPSIM_MUJOCO_CACHE")
        .map(PathBuf::from)
        .or_else(|| env::var_os("XDG_CACHE_HOME").map(|d| PathBuf::from(d).join("graspsim")))
        .or_else(|| env::var_os("HOME").map(|d| PathBuf::from(d).join(".cache").join("graspsim")))
        .ok_or("neither GRASPSIM_MUJOCO_CACHE, XDG_CACHE_HOME nor HOME is set")?;
    fs::create_dir_all(&cache).map_err(|e| format!("cannot create {}: {e}", cache.display()))?;
    let wheel = cache.join(WHEEL_NAME);
    if !wheel.is_file() || sha256_hex(&wheel)? != WHEEL_SHA256 {
        let _ = fs::remove_file(&wheel);
        download_wheel(&cache)?;
    }
    let digest = sha256_hex(&wheel)?;
    if digest != WHEEL_SHA256 {
        let _ = fs::remove_file(&wheel);
        return Err(format!(
            "{} has sha256 {digest}, expected {WHEEL_SHA256}",
            wheel.display()
        ));
    }
    Ok(wheel)
}

fn download_wheel(cache: &Path) -> Result<(), String> {
    let args = [
        "-m",
        "pip",
        "download",
        "--no-deps",
        "--only-binary=:all:",
        "--python-version",
        "3.11",
        "--platform",
        "manylinux_2_28_x86_64",
        "--dest",
    ];
    let mut last_error = String::from("no python interpreter found");
    for python in ["python3", "python"] {
        let output = Command::new(python)
            .args(args)
            .arg(cache)
            .arg("mujoco==3.17.0")
            .output();
        match output {
            Ok(out) if out.status.success() => return Ok(()),
            Ok(out) => {
                last_error = format!(
                    "`{python} -m pip download mujoco==3.17.0` failed: {}",
                    String::from_utf8_lossy(&out.stderr).trim()
                )
            }
            Err(e) => last_error = format!("cannot run {python}: {e}"),
        }
    }
    Err(last_error)
}

fn sha256_hex(path: &Path) -> Result<String, String> {
    use sha2::Digest;
    let bytes = fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let digest = sha2::Sha256::digest(&bytes);
    Ok(digest.iter().map(|b| format!("{b:02x}")).collect())
}

//! Link settings of the harnesses: AFL++'s runtime (`afl-compiler-rt.o`, built by
//! `cargo afl config --build`, found by `cargo afl`'s own rule, passed in `AFL_RT`) and the
//! rpath to the MuJoCo library graspsim links (graspsim's build script adds it to graspsim's own
//! binaries only).

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=AFL_RT");
    let dir = match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) => std::path::PathBuf::from(dir),
        Err(_) => {
            let manifest =
                std::path::PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
            manifest.join("..").join("vendor-mujoco").join("lib")
        }
    };
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", dir.display());
    if let Ok(rt) = std::env::var("AFL_RT") {
        println!("cargo::rustc-link-arg-bins={rt}");
    }
}

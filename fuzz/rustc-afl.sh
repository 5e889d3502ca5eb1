#!/usr/bin/env bash
# RUSTC_WRAPPER for the harness build: instruments for AFL++ (the flags `cargo afl build` gives,
# see cargo-afl's main.rs) only the crates whose code reads the fuzzed bytes: graspsim, the TOML
# parser stack, urdf-rs and its XML parsers, and the harnesses. The other dependencies (MuJoCo
# bindings, nalgebra, parry, plotters, ...) are built as for graspsim itself, so their artifacts
# can be reused and a build takes minutes instead of an hour on two cores.
rustc="$1"
shift
name=""
prev=""
optimised=no
for a in "$@"; do
    [ "$prev" = "--crate-name" ] && name="$a"
    [ "$a" = "opt-level=3" ] && optimised=yes
    prev="$a"
done
# Build scripts and their dependencies (built at opt-level 0, cargo's build-override) link no
# AFL runtime and are never instrumented.
[ "$optimised" = yes ] || exec "$rustc" "$@"
case "$name" in
    graspsim | graspsim_fuzz | pcd | ply | scene | campaign | models | urdf | \
        toml | toml_parser | toml_datetime | serde_spanned | winnow | \
        urdf_rs | quick_xml | serde_xml_rs | xml | xml_rs | RustyXML)
        exec "$rustc" "$@" -C debug-assertions -C overflow-checks -C codegen-units=1 \
            -C passes=sancov-module -C llvm-args=-sanitizer-coverage-level=3 \
            -C llvm-args=-sanitizer-coverage-trace-pc-guard \
            -C llvm-args=-sanitizer-coverage-prune-blocks=0 \
            -C llvm-args=-sanitizer-coverage-trace-compares --cfg fuzzing
        ;;
esac
exec "$rustc" "$@"

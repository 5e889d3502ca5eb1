#!/usr/bin/env bash
# Coverage-guided fuzzing of graspsim's readers with cargo-afl + AFL++ on stable Rust.
#
#   fuzz/run.sh setup                  install afl++ (Debian) and cargo-afl, build AFL++'s Rust runtime
#   fuzz/run.sh build                  build the nine harnesses (instrumented) into fuzz/target/
#   fuzz/run.sh fuzz SECONDS [T...]    fuzz each target T (default: all nine) for SECONDS, all at
#                                      once at nice 19; output in fuzz/out/<T>/ (not committed)
#   fuzz/run.sh stats [T...]           print execs_done, corpus_count, bitmap_cvg, crashes, hangs
#   fuzz/run.sh cmin [T...]            minimise the queue into fuzz/corpus/<T>/ (committed; cover.py)
#
# Inputs: fuzz/seeds/<T>/ (written by fuzz/seeds.py from ../shared/data/real, scenes/ and models/)
# plus the committed fuzz/corpus/<T>/ and fuzz/crashes/<T>/. Crash and hang inputs land in
# fuzz/out/<T>/default/{crashes,hangs}/; a fixed one is copied to fuzz/crashes/<T>/, where
# tests/fuzz_corpus.rs runs it (with the whole corpus) on every `cargo test`.
set -euo pipefail
self="$(cd "$(dirname "$0")" && pwd)/$(basename "$0")" # for the stats after `fuzz` (any cwd)
cd "$(dirname "$0")"
ALL="pcd ply scene campaign models urdf obj stl ply_mesh"

dict_of() {
    case "$1" in
        pcd | ply | urdf) echo "dict/$1.dict" ;;
        ply_mesh) echo "dict/ply.dict" ;;
        obj | stl) echo "dict/mesh.dict" ;;
        *) echo "dict/toml.dict" ;;
    esac
}

cmd=${1:-}
shift || true
case "$cmd" in
    setup)
        apt-get install -y afl++
        cargo install cargo-afl --version 0.18.2 --locked
        cargo afl config --build --force
        ;;
    build)
        # `cargo afl build` would instrument and rebuild all ~250 dependencies with one codegen unit
        # each (an hour on two cores); rustc-afl.sh instruments only the crates that parse the
        # fuzzed bytes, and the uninstrumented rest is reused from graspsim's own release build.
        v=$(rustc -V)
        rt="$HOME/.local/share/afl.rs/rustc-$(echo "$v" | awk '{print $2}')-$(echo "$v" | awk '{print substr($3, 2, 7)}')"
        rt=$(ls "$rt"/afl.rs-*/afl-llvm/afl-compiler-rt.o | tail -1)
        if [ ! -d target/release ] && [ -d ../target/release ]; then
            mkdir -p target
            cp -a ../target/release target/release
            # The instrumented crates' reused artifacts must be rebuilt.
            rm -rf target/release/.fingerprint/{toml,toml_parser,toml_datetime,serde_spanned,winnow,urdf-rs,quick-xml,serde-xml-rs,xml-rs,RustyXML}-*
        fi
        AFL_RT="$rt" RUSTC_WRAPPER="$PWD/rustc-afl.sh" cargo build --release
        ;;
    fuzz)
        seconds=${1:?seconds}
        shift
        targets=${*:-$ALL}
        python3 seeds.py
        mkdir -p out
        for t in $targets; do
            rm -rf "out/in/$t" "out/$t"
            mkdir -p "out/in/$t"
            cp seeds/"$t"/* "out/in/$t/"
            cp corpus/"$t"/* crashes/"$t"/* "out/in/$t/" 2>/dev/null || true
            # -t 5000+: a run over 5 s is a hang (seeds that slow are skipped); -m 2048: an
            # allocation past 2 GiB is a crash. AFL_NO_AFFINITY: more fuzzers than cores.
            AFL_NO_UI=1 AFL_NO_AFFINITY=1 AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 \
                nice -n 19 cargo afl fuzz -V "$seconds" -t 5000+ -m 2048 -x "$(dict_of "$t")" \
                -i "out/in/$t" -o "out/$t" -- "target/release/$t" >"out/$t.log" 2>&1 &
        done
        wait
        "$self" stats $targets
        ;;
    stats)
        targets=${*:-$ALL}
        printf '%-9s %8s %10s %8s %8s %11s %8s %6s\n' target run_s execs_done execs/s corpus bitmap_cvg crashes hangs
        for t in $targets; do
            f="out/$t/default/fuzzer_stats"
            [ -f "$f" ] || { echo "$t: no $f"; continue; }
            v() { awk -F' *: *' -v k="$1" '$1 == k { print $2 }' "$f"; }
            run=$(($(v last_update) - $(v start_time)))
            printf '%-9s %8s %10s %8s %8s %11s %8s %6s\n' "$t" "$run" "$(v execs_done)" \
                "$(v execs_per_sec)" "$(v corpus_count)" "$(v bitmap_cvg)" "$(v saved_crashes)" "$(v saved_hangs)"
        done
        ;;
    cmin)
        # afl-cmin -e (edges, not hit counts), then cover.py keeps the inputs that reach the most
        # edges: at most 150 (pcd, ply: small files) or 60 per target. AFL++'s own tools first
        # on PATH: Debian's afl-showmap (4.04c) lacks options the bundled afl-cmin passes.
        targets=${*:-$ALL}
        v=$(rustc -V)
        bin="$HOME/.local/share/afl.rs/rustc-$(echo "$v" | awk '{print $2}')-$(echo "$v" | awk '{print substr($3, 2, 7)}')"
        bin=$(dirname "$(ls "$bin"/afl.rs-*/afl/bin/afl-fuzz | tail -1)")
        for t in $targets; do
            rm -rf "out/cmin/$t" "out/traces/$t" "out/cover/$t"
            mkdir -p out/cmin out/traces out/cover
            PATH="$bin:$PATH" AFL_NO_AFFINITY=1 nice -n 19 "$bin/afl-cmin.bash" -e -t 5000 -m 2048 \
                -i "out/$t/default/queue" -o "out/cmin/$t" -- "target/release/$t" >"out/cmin-$t.log" 2>&1
            PATH="$bin:$PATH" AFL_NO_AFFINITY=1 nice -n 19 "$bin/afl-showmap" -e -q -t 5000 -m 2048 \
                -i "out/cmin/$t" -o "out/traces/$t" -- "target/release/$t" >/dev/null 2>&1 || true
            case "$t" in pcd | ply) cap=150 ;; *) cap=60 ;; esac
            echo "$t: afl-cmin -e kept $(ls "out/cmin/$t" | wc -l);" \
                "$(python3 cover.py "out/traces/$t" "out/cmin/$t" "out/cover/$t" "$cap")"
            rm -rf "corpus/$t"
            mkdir -p "corpus/$t"
            for f in out/cover/"$t"/*; do
                cp "$f" "corpus/$t/$(sha256sum "$f" | cut -c1-16)"
            done
            echo "$t: $(ls "corpus/$t" | wc -l) files, $(du -sb "corpus/$t" | cut -f1) bytes"
        done
        ;;
    *)
        sed -n '2,15p' "$0"
        exit 2
        ;;
esac

//! The fuzzers' findings as regression tests, no fuzzer needed (issue 17, item 6): every file of
//! the committed minimised corpora (`fuzz/corpus/<target>/`) and every input that once crashed or
//! hung a reader (`fuzz/crashes/<target>/`) goes through the same entry functions the AFL
//! harnesses call (`fuzz/src/lib.rs`, included here), and must come back (accepted or refused
//! with an error) without a panic, each within a bound, so a hang fails instead of blocking.
#![cfg(feature = "sim")] // the harnesses read models and campaigns too (world, campaign)

#[path = "../fuzz/src/lib.rs"]
mod entries;

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

/// How long one input may take. The slowest committed input runs in well under a second in a
/// release build; the bound only turns a hang into a failure.
const PER_INPUT: Duration = Duration::from_secs(20);

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

/// The files of `dir`, sorted, less dot-files (`.keep` holds an empty folder in git).
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file()
                        && !p
                            .file_name()
                            .is_some_and(|n| n.to_string_lossy().starts_with('.'))
                })
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

/// Outcome of one input: accepted, refused, panicked (with the message) or still running.
#[derive(Debug, PartialEq)]
enum Outcome {
    Accepted,
    Refused,
    Panicked(String),
    TimedOut,
}

/// Runs `bytes` through the reader of `target` on a thread of its own, within [`PER_INPUT`].
fn run_bounded(target: &'static str, bytes: Vec<u8>) -> Outcome {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let result = std::panic::catch_unwind(|| entries::run(target, &bytes));
        let outcome = match result {
            Ok(true) => Outcome::Accepted,
            Ok(false) => Outcome::Refused,
            Err(payload) => Outcome::Panicked(
                payload
                    .downcast_ref::<String>()
                    .cloned()
                    .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default(),
            ),
        };
        let _ = tx.send(outcome);
    });
    rx.recv_timeout(PER_INPUT).unwrap_or(Outcome::TimedOut)
}

/// Runs every file of `dir` through `target`; returns (accepted, refused, failures).
fn run_dir(target: &'static str, dir: &Path) -> (usize, usize, Vec<String>) {
    let (mut accepted, mut refused, mut failures) = (0, 0, Vec::new());
    for path in files(dir) {
        let bytes = std::fs::read(&path).expect("reads a committed input");
        match run_bounded(target, bytes) {
            Outcome::Accepted => accepted += 1,
            Outcome::Refused => refused += 1,
            Outcome::Panicked(msg) => failures.push(format!("{}: panicked: {msg}", path.display())),
            Outcome::TimedOut => {
                failures.push(format!("{}: still running after {PER_INPUT:?}", path.display()))
            }
        }
    }
    (accepted, refused, failures)
}

#[test]
fn every_committed_corpus_input_returns_without_panic() {
    let mut failures = Vec::new();
    for target in entries::TARGETS {
        let dir = fuzz_dir().join("corpus").join(target);
        let (accepted, refused, mut failed) = run_dir(target, &dir);
        assert!(
            accepted + refused + failed.len() >= 5,
            "{}: a minimised corpus of at least 5 inputs is committed",
            dir.display()
        );
        // The corpora grew from the shipped and real files: some inputs are valid, so the readers'
        // accepting paths are run too, not only their first error.
        assert!(accepted > 0, "{}: no input was accepted", dir.display());
        failures.append(&mut failed);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn every_input_that_once_crashed_a_reader_is_refused_cleanly() {
    let mut failures = Vec::new();
    for target in entries::TARGETS {
        let (_, _, mut failed) = run_dir(target, &fuzz_dir().join("crashes").join(target));
        failures.append(&mut failed);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    // Inputs are only added here for a finding; the folders exist even when a target found none.
    for target in entries::TARGETS {
        assert!(
            fuzz_dir().join("crashes").join(target).is_dir(),
            "fuzz/crashes/{target}/ exists"
        );
    }
}

#[test]
fn a_panicking_reader_is_reported_as_a_panic() {
    // The runner itself: a panic inside the entry (here: an unknown target) must come back as a
    // panic, never as a refusal, or the tests above could not fail.
    match run_bounded("no-such-target", Vec::new()) {
        Outcome::Panicked(msg) => assert!(msg.contains("no-such-target"), "{msg}"),
        other => panic!("expected a panic, found {other:?}"),
    }
}

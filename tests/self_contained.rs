//! The repository stands alone: no test or example reads a file outside it, and none passes
//! when its data is missing by printing that it skips.
//!
//! Every `.rs` file under `tests/` and `examples/` is read as text and refused when it names the
//! shared folder beside the work tree, an absolute path of the machine the project is developed
//! on (its work, root or home folders), or prints that it skips (the fragments are in
//! [`forbidden`]). Real data lives in
//! `tests/data/real/` (its README gives origin and licence); benchmarks, which may read the larger
//! sets beside the repository, are not checked here. `.ci/run` runs the suite from a copy of the
//! repository in a temporary directory with nothing beside it, so a path this check misses still
//! fails there.
//!
//! The unit checks at the end feed the checker lines it must refuse, so it cannot pass by
//! matching nothing.

use std::path::{Path, PathBuf};

/// The fragments that mark a path outside the repository or a test that skips. Built from pieces
/// so that this file does not match itself.
fn forbidden() -> Vec<String> {
    vec![
        format!("..{}shared", '/'),
        format!("{}work{}", '/', '/'),
        format!("{}root{}", '/', '/'),
        format!("{}home{}", '/', '/'),
        format!("skip{}", "ped:"),
        format!("skip{}", "ping "),
    ]
}

/// The lines of `text` that contain a forbidden fragment, as `(line number, fragment)`.
fn offending_lines(text: &str) -> Vec<(usize, String)> {
    let fragments = forbidden();
    text.lines()
        .enumerate()
        .filter_map(|(i, line)| {
            fragments
                .iter()
                .find(|f| line.contains(f.as_str()))
                .map(|f| (i + 1, f.clone()))
        })
        .collect()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

#[test]
fn no_test_or_example_reads_outside_the_repository_or_skips() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("tests"), &mut files);
    rust_files(&root.join("examples"), &mut files);
    assert!(files.len() > 20, "found only {} files", files.len());
    let mut bad = Vec::new();
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        for (line, fragment) in offending_lines(&text) {
            bad.push(format!("{}:{line}: {fragment}", file.display()));
        }
    }
    assert!(bad.is_empty(), "outside paths or skips:\n{}", bad.join("\n"));
}

#[test]
fn the_real_test_data_is_in_the_repository_with_its_origin() {
    let data = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/real");
    let readme = std::fs::read_to_string(data.join("README.md")).expect("tests/data/real/README.md");
    assert!(data.join("haf_grasping/LICENSE").exists());
    for dir in ["haf_grasping", "osd"] {
        for entry in std::fs::read_dir(data.join(dir)).unwrap() {
            let name = entry.unwrap().file_name().into_string().unwrap();
            if name.ends_with(".pcd") {
                assert!(
                    readme.contains(name.trim_end_matches(".pcd")),
                    "{dir}/{name} is not described in tests/data/real/README.md"
                );
            }
        }
    }
}

#[test]
fn the_checker_refuses_outside_paths_and_skips() {
    let shared = format!("let d = root().join(\"..{}shared/data/real\");", '/');
    let absolute = format!("PathBuf::from(\"{}work{}shared\")", '/', '/');
    let skip = format!("eprintln!(\"skip{} no data\");", "ped:");
    for line in [shared, absolute, skip] {
        assert_eq!(offending_lines(&line).len(), 1, "{line}");
    }
    assert!(offending_lines("let d = root().join(\"tests/data/real\");").is_empty());
}

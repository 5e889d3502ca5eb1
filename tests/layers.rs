//! The layers of docs/DESIGN.md hold: every `crate::` path in `src/` points down the order written
//! in DESIGN's fenced `layers` block (one top-level module a line, the bottom layer first), never
//! up or sideways into a later module.
//!
//! Each file of `src/` belongs to its top-level module (`src/cloud/grid.rs` → `cloud`,
//! `src/math.rs` → `math`; `src/main.rs` and `src/cli/`, the binary, → `cli`, whose
//! `graspsim::` paths count as `crate::` ones). Every `crate::NAME` in code (in `use` lines,
//! grouped ones such as `use crate::{math::Point3, io};`, and paths written inline) names a
//! module the file imports; comments are skipped. A module may import itself and the modules
//! before it. For example the line
//!
//! ```text
//! use crate::campaign::record::TrialRecord;
//! ```
//!
//! in `src/cloud/filter.rs` is rejected (`cloud` → `campaign`: `campaign` comes after `cloud`),
//! and so is `use crate::{math::Point3, report::paper};` in `src/io/pcd.rs` (`io` → `report`);
//! `use crate::math::Point3;` there is accepted. The unit checks at the end feed such lines to
//! the same checker, so this test cannot pass by finding no imports.

mod common;

use common::root;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// The layer order from DESIGN's ```` ```layers ```` block: the first word of each line that is
/// not blank; `#` starts a comment.
fn layer_order(design: &str) -> Vec<String> {
    let mut in_block = false;
    let mut order = Vec::new();
    for line in design.lines() {
        let t = line.trim();
        if !in_block {
            in_block = t == "```layers";
            continue;
        }
        if t.starts_with("```") {
            return order;
        }
        let text = t.split('#').next().unwrap_or("").trim();
        if let Some(name) = text.split_whitespace().next() {
            order.push(name.to_string());
        }
    }
    panic!("docs/DESIGN.md has no closed ```layers block");
}

/// The top-level module a file of `src/` belongs to (`None` for the crate root, `lib.rs`).
fn module_of(relative: &Path) -> Option<String> {
    let mut parts = relative
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned());
    let first = parts.next()?;
    let rest = parts.next();
    let name = match rest {
        Some(_) => first,
        None => first.strip_suffix(".rs")?.to_string(),
    };
    match name.as_str() {
        "lib" => None,
        "main" | "cli" => Some("cli".into()),
        _ => Some(name),
    }
}

/// The code of `text` without comments and string contents: line comments (`//`, `///`, `//!`),
/// block comments and what string literals (plain, byte, raw) hold are dropped, so neither a
/// `//` nor a `crate::` inside a string counts.
fn strip_comments(text: &str) -> String {
    let bytes = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let mut in_string = false;
    let mut block_depth = 0usize;
    while i < bytes.len() {
        let c = bytes[i];
        let next = bytes.get(i + 1).copied();
        if block_depth > 0 {
            if c == b'*' && next == Some(b'/') {
                block_depth -= 1;
                i += 2;
            } else if c == b'/' && next == Some(b'*') {
                block_depth += 1;
                i += 2;
            } else {
                if c == b'\n' {
                    out.push('\n');
                }
                i += 1;
            }
            continue;
        }
        if in_string {
            if c == b'\\' {
                i += 2;
                continue;
            }
            if c == b'"' {
                in_string = false;
                out.push('"');
            } else if c == b'\n' {
                out.push('\n');
            }
            i += 1;
            continue;
        }
        let raw_start = match i.checked_sub(1).map(|k| bytes[k]) {
            None => true,
            Some(b'b') => i < 2 || !is_ident_byte(bytes[i - 2]),
            Some(p) => !is_ident_byte(p),
        };
        if c == b'r' && raw_start {
            // A raw string r"..." / r#"..."# (or br"..."): dropped whole, whatever quotes it holds.
            let hashes = bytes[i + 1..].iter().take_while(|&&b| b == b'#').count();
            if bytes.get(i + 1 + hashes) == Some(&b'"') {
                let close: String = std::iter::once('"')
                    .chain(std::iter::repeat_n('#', hashes))
                    .collect();
                let body = i + 2 + hashes;
                let end = text[body..]
                    .find(&close)
                    .map_or(text.len(), |e| body + e + close.len());
                out.push_str("\"\"");
                i = end;
                continue;
            }
        }
        match (c, next) {
            (b'/', Some(b'/')) => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            (b'/', Some(b'*')) => {
                block_depth = 1;
                i += 2;
            }
            (b'"', _) => {
                // A char literal '"' is not a string.
                let quoted_char = i > 0 && bytes[i - 1] == b'\'' && next == Some(b'\'');
                in_string = !quoted_char;
                out.push('"');
                i += 1;
            }
            _ => {
                // Keep the text byte-exact for ASCII; other UTF-8 bytes cannot start a path.
                out.push(if c.is_ascii() { c as char } else { ' ' });
                i += 1;
            }
        }
    }
    out
}

fn is_ident_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

/// The top-level modules `code` names through `root::` (`crate` or, in the binary, `graspsim`):
/// `root::NAME` and every first name inside a group `root::{a::b, c, ...}`.
fn imported_modules(code: &str, root: &str) -> BTreeSet<String> {
    let bytes = code.as_bytes();
    let pattern = format!("{root}::");
    let mut found = BTreeSet::new();
    let mut start = 0;
    while let Some(pos) = code[start..].find(&pattern) {
        let at = start + pos;
        start = at + pattern.len();
        // `crate::` must stand alone (not `mycrate::`); `$crate::` counts.
        if at > 0 && is_ident_byte(bytes[at - 1]) {
            continue;
        }
        let rest = &code[start..];
        if let Some(group) = rest.strip_prefix('{') {
            let mut depth = 1usize;
            let mut item = String::new();
            let mut items = Vec::new();
            for ch in group.chars() {
                match ch {
                    '{' => {
                        depth += 1;
                        item.push(ch);
                    }
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            break;
                        }
                        item.push(ch);
                    }
                    ',' if depth == 1 => items.push(std::mem::take(&mut item)),
                    _ => item.push(ch),
                }
            }
            items.push(item);
            for item in items {
                let name: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.is_empty() && name != "self" {
                    found.insert(name);
                }
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                found.insert(name);
            }
        }
    }
    found
}

/// Every import of `file` (path relative to `src/`) with `text` that breaks `order`, as
/// "file: from → to (why)"; a module missing from the order is a violation too.
fn violations(file: &Path, text: &str, order: &[String]) -> Vec<String> {
    let Some(from) = module_of(file) else {
        return Vec::new();
    };
    let rank = |m: &str| order.iter().position(|o| o == m);
    let Some(from_rank) = rank(&from) else {
        return vec![format!(
            "{}: module `{from}` is not in DESIGN's layers block",
            file.display()
        )];
    };
    let code = strip_comments(text);
    let mut imports = imported_modules(&code, "crate");
    if from == "cli" {
        imports.extend(imported_modules(&code, "graspsim"));
    }
    let mut out = Vec::new();
    for to in imports {
        if to == from || to == "Error" || to == "Result" {
            // The crate root's re-exports of the error type are below every layer.
            continue;
        }
        match rank(&to) {
            Some(r) if r < from_rank => {}
            Some(_) => out.push(format!(
                "{}: `{from}` imports `{to}`, which comes after it in DESIGN's layers",
                file.display()
            )),
            None => out.push(format!(
                "{}: `{from}` imports `{to}`, which is not in DESIGN's layers block",
                file.display()
            )),
        }
    }
    out
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    entries.sort();
    for path in entries {
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|x| x == "rs") {
            out.push(path);
        }
    }
}

fn design_order() -> Vec<String> {
    let design = std::fs::read_to_string(root().join("docs/DESIGN.md")).unwrap();
    layer_order(&design)
}

#[test]
fn every_import_in_src_points_down_the_layers_of_design() {
    let order = design_order();
    let src = root().join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let mut problems = Vec::new();
    let mut modules = BTreeSet::new();
    let mut imports_seen = 0;
    for path in &files {
        let relative = path.strip_prefix(&src).unwrap();
        let text = std::fs::read_to_string(path).unwrap();
        if let Some(m) = module_of(relative) {
            modules.insert(m);
        }
        imports_seen += imported_modules(&strip_comments(&text), "crate").len();
        problems.extend(violations(relative, &text, &order));
    }
    assert!(
        imports_seen > 100,
        "found only {imports_seen} imports: the scan is broken"
    );
    for m in &order {
        assert!(
            modules.contains(m),
            "DESIGN's layers name `{m}`, which src/ does not have"
        );
    }
    assert!(
        problems.is_empty(),
        "imports against the layers:\n{}",
        problems.join("\n")
    );
}

#[test]
fn design_order_has_each_module_once() {
    let order = design_order();
    let unique: BTreeSet<&String> = order.iter().collect();
    assert_eq!(unique.len(), order.len(), "{order:?}");
    assert_eq!(order.first().map(String::as_str), Some("math"));
    assert_eq!(order.last().map(String::as_str), Some("cli"));
}

#[test]
fn a_back_import_is_rejected() {
    let order = design_order();
    let v = violations(Path::new("cloud/x.rs"), "use crate::campaign::X;\n", &order);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("`cloud` imports `campaign`"), "{v:?}");
    // Grouped, multi-line, and written inline in code.
    let grouped = "use crate::{\n    math::Point3,\n    report::paper::{self, OBJECTS},\n};\n";
    let v = violations(Path::new("io/pcd.rs"), grouped, &order);
    assert_eq!(v.len(), 1, "{v:?}");
    assert!(v[0].contains("`io` imports `report`"), "{v:?}");
    let inline = "fn f() { let _ = crate::grasp::planner::PLANNER_NAMES; }\n";
    assert_eq!(violations(Path::new("segment/mod.rs"), inline, &order).len(), 1);
    // The binary's `graspsim::` paths count; a module not in the order is refused.
    assert!(violations(Path::new("cli.rs"), "use graspsim::world::Models;", &order).is_empty());
    assert_eq!(
        violations(Path::new("novel/mod.rs"), "use crate::math::Point3;", &order).len(),
        1
    );
}

#[test]
fn imports_down_the_layers_and_comments_pass() {
    let order = design_order();
    let text = "use crate::math::Point3;\nuse crate::{error::Result, cloud::PointCloud};\n\
                /// See [`crate::campaign::X`].\n// use crate::report::Y;\n\
                fn f() -> &'static str { \"https://x\" } // crate::exec\n\
                const Q: &str = r#\"a \" // crate::sensor \"#; const C: char = '\"';\n\
                /* crate::world */ use crate::cloud::grid;\n";
    assert_eq!(
        violations(Path::new("io/mod.rs"), text, &order),
        Vec::<String>::new()
    );
    assert_eq!(
        imported_modules(&strip_comments(text), "crate"),
        ["cloud", "error", "math"].into_iter().map(String::from).collect()
    );
    // `mycrate::x` is not a `crate::` path.
    assert!(imported_modules("use mycrate::report;", "crate").is_empty());
}

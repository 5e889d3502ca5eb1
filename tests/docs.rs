//! The user documentation stays true: the README is a front page whose links all resolve, and
//! docs/cli.md describes every command and option that `graspsim --help` lists, and no other.

mod common;

use common::root;
use std::path::Path;

fn read(relative: &str) -> String {
    let path = root().join(relative);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The targets of the inline Markdown links and images of `text` (`[text](target)`), without
/// their `#anchor`; external (`http...`) and pure-anchor links are left out.
fn link_targets(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(at) = rest.find("](") {
        rest = &rest[at + 2..];
        let Some(end) = rest.find(')') else { break };
        let target = rest[..end].split('#').next().unwrap_or("").trim();
        if !target.is_empty() && !target.starts_with("http") {
            out.push(target.to_string());
        }
        rest = &rest[end..];
    }
    out
}

/// Every relative link of the Markdown file `relative` names an existing file.
fn links_resolve(relative: &str) {
    let text = read(relative);
    let base = root().join(relative).parent().unwrap().to_path_buf();
    let targets = link_targets(&text);
    assert!(!targets.is_empty(), "{relative} has no links");
    let missing: Vec<&String> = targets
        .iter()
        .filter(|t| !base.join(Path::new(t)).exists())
        .collect();
    assert!(
        missing.is_empty(),
        "{relative} links to missing files: {missing:?}"
    );
}

#[test]
fn the_readme_is_a_front_page_whose_links_resolve() {
    let readme = read("README.md");
    let lines = readme.lines().count();
    assert!(
        lines <= 200,
        "README.md has {lines} lines (a front page: at most 200)"
    );
    assert!(
        readme.contains("cargo test --release && cargo test --release --no-default-features"),
        "the test command"
    );
    assert!(readme.contains("cargo run --release -- campaign"), "the main job");
    links_resolve("README.md");
}

#[test]
fn the_docs_links_resolve() {
    for doc in [
        "docs/cli.md",
        "docs/formats.md",
        "docs/results.md",
        "docs/extending.md",
    ] {
        links_resolve(doc);
    }
}

#[test]
fn link_targets_are_found_and_anchors_dropped() {
    let text = "see [a](docs/a.md#x), ![f](b.png) and [web](https://x.org) or [here](#top)";
    assert_eq!(link_targets(text), vec!["docs/a.md", "b.png"]);
}

#[cfg(feature = "sim")]
mod cli_reference {
    use super::read;
    use std::collections::BTreeSet;
    use std::process::Command;

    fn help(args: &[&str]) -> String {
        let out = Command::new(env!("CARGO_BIN_EXE_graspsim"))
            .args(args)
            .arg("--help")
            .output()
            .expect("runs graspsim");
        assert!(out.status.success(), "graspsim {args:?} --help");
        String::from_utf8(out.stdout).unwrap()
    }

    /// The subcommands of `graspsim --help` (the `Commands:` block), without `help`.
    fn commands(top: &str) -> Vec<String> {
        top.lines()
            .skip_while(|l| !l.starts_with("Commands:"))
            .skip(1)
            .take_while(|l| l.starts_with("  "))
            .filter_map(|l| l.split_whitespace().next())
            .filter(|c| *c != "help")
            .map(str::to_string)
            .collect()
    }

    /// The long options (`--name`) in `text`.
    fn long_options(text: &str) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        for (at, _) in text.match_indices("--") {
            let name: String = text[at + 2..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
                .collect();
            if name.chars().next().is_some_and(|c| c.is_ascii_lowercase()) {
                out.insert(name);
            }
        }
        out
    }

    /// The options a command's `--help` lists (its `Options:` block), without help and version.
    fn help_options(text: &str) -> BTreeSet<String> {
        let block: String = text
            .lines()
            .skip_while(|l| !l.starts_with("Options:"))
            .filter(|l| l.trim_start().starts_with('-'))
            .map(|l| l.split_whitespace().find(|w| w.starts_with("--")).unwrap_or(""))
            .collect::<Vec<_>>()
            .join(" ");
        let mut options = long_options(&block);
        options.remove("help");
        options.remove("version");
        options
    }

    /// The section `## graspsim NAME` of docs/cli.md, up to the next `## ` heading.
    fn section<'a>(doc: &'a str, name: &str) -> Option<&'a str> {
        let heading = format!("\n## graspsim {name}\n");
        let start = doc.find(&heading)? + heading.len();
        let end = doc[start..].find("\n## ").map_or(doc.len(), |e| start + e);
        Some(&doc[start..end])
    }

    #[test]
    fn docs_cli_md_covers_every_command_and_option_of_help() {
        let doc = read("docs/cli.md");
        let preamble = &doc[..doc.find("\n## graspsim").expect("a command section")];
        let everywhere = help_options(&help(&[]));
        assert!(everywhere.contains("models"), "{everywhere:?}");
        for option in &everywhere {
            assert!(
                preamble.contains(&format!("`--{option}")),
                "--{option} in the preamble"
            );
        }
        let names = commands(&help(&[]));
        assert!(names.len() >= 9, "{names:?}");
        let mut problems = Vec::new();
        for name in &names {
            let Some(text) = section(&doc, name) else {
                problems.push(format!("no section `## graspsim {name}`"));
                continue;
            };
            let listed = help_options(&help(&[name]));
            for option in listed.difference(&everywhere) {
                if !text.contains(&format!("`--{option}")) {
                    problems.push(format!("graspsim {name}: --{option} is not described"));
                }
            }
            let table: String = text
                .lines()
                .filter(|l| l.starts_with("| `--"))
                .collect::<Vec<_>>()
                .join("\n");
            for option in long_options(&table).difference(&listed) {
                problems.push(format!(
                    "graspsim {name}: --{option} is described but not in --help"
                ));
            }
        }
        assert!(problems.is_empty(), "docs/cli.md:\n{}", problems.join("\n"));
    }

    #[test]
    fn the_help_parsers_find_what_they_should() {
        let top = "Usage: x\n\nCommands:\n  plan  Plan\n  help  Print\n\nOptions:\n      --models <M>  d\n  -h, --help  h\n";
        assert_eq!(commands(top), vec!["plan"]);
        assert_eq!(help_options(top).into_iter().collect::<Vec<_>>(), vec!["models"]);
        let doc = "intro\n## graspsim plan\n| `--out X` | o |\n## graspsim scan\nz";
        assert_eq!(section(doc, "plan"), Some("| `--out X` | o |"));
    }
}

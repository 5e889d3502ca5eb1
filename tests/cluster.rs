//! Campaigns cut into shards (`campaign --shard K/N`) and put back together (`merge`), issue 26:
//! for N in 1..=7 the paper campaign's shards merge into a folder that `check --exact` finds
//! identical to the committed single run (results/baseline/, which tests/paper_campaign.rs holds
//! to a fresh run) and whose trials.csv equals it outside the timing columns; a missing, doubled or
//! foreign shard, a shard that did not finish and a trial in two shards are refused (exit 2,
//! naming the shard and what differs). The Slurm run of the same is .ci/slurm.sh.
#![cfg(feature = "sim")] // needs the simulator (MuJoCo) and the graspsim binary

mod common;

use common::cli::{graspsim, text};
use common::results::without_timings;
use common::root;
use std::path::{Path, PathBuf};
use std::process::Output;

/// Runs shard `k`/`n` of `campaign` into `out`.
fn shard(campaign: &Path, k: usize, n: usize, out: &Path, extra: &[&str]) {
    let s = format!("{k}/{n}");
    let mut args = vec!["--shard", &s];
    args.extend_from_slice(extra);
    let o = common::cli::campaign(campaign, out, &root(), &args);
    assert!(o.status.success(), "shard {s}: {}", text(&o));
}

fn merge(out: &Path, dirs: &[PathBuf]) -> Output {
    let mut args = vec!["merge".to_string(), out.display().to_string()];
    args.extend(dirs.iter().map(|d| d.display().to_string()));
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    graspsim(&args, &root())
}

/// `check DIR --baseline BASE --exact` passes, paired.
fn check_exact(dir: &Path, base: &Path) {
    let o = graspsim(
        &[
            "check",
            dir.to_str().unwrap(),
            "--baseline",
            base.to_str().unwrap(),
            "--exact",
        ],
        &root(),
    );
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    // The first line names the experiments compared (the same one, maybe another build); the
    // second says the comparison is paired.
    assert!(t.starts_with("same experiment"), "{t}");
    assert!(
        t.lines()
            .nth(1)
            .is_some_and(|l| l.starts_with("paired comparison")),
        "{t}"
    );
}

#[test]
fn the_paper_campaigns_shards_merge_into_the_single_run_for_n_1_to_7() {
    let campaign = root().join("scenes/paper.toml");
    let baseline = root().join("results/baseline");
    let single = without_timings(&baseline.join("trials.csv"));
    let work = tempfile::tempdir().unwrap();
    for n in 1..=7 {
        let dirs: Vec<PathBuf> = (1..=n).map(|k| work.path().join(format!("n{n}/{k}"))).collect();
        let mut sizes = Vec::new();
        for (k, dir) in dirs.iter().enumerate() {
            shard(&campaign, k + 1, n, dir, &[]);
            let run: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(dir.join("run.json")).unwrap()).unwrap();
            assert_eq!(run["shard"], format!("{}/{n}", k + 1));
            assert!(run["campaign_hash"].is_string());
            sizes.push(run["shard_trials"].as_u64().unwrap());
        }
        // Shards in reverse order: the merge sorts them.
        let mut given = dirs.clone();
        given.reverse();
        let merged = work.path().join(format!("n{n}/merged"));
        let o = merge(&merged, &given);
        assert!(o.status.success(), "n = {n}: {}", text(&o));
        check_exact(&merged, &baseline);
        assert_eq!(without_timings(&merged.join("trials.csv")), single, "n = {n}");
        assert_eq!(sizes.iter().sum::<u64>() as usize, single.len() - 1, "{sizes:?}");
        let run: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(merged.join("run.json")).unwrap()).unwrap();
        let shards = run["shards"].as_array().unwrap();
        assert_eq!(shards.len(), n);
        assert!(shards.iter().all(|s| s["machine"].is_string()), "{run}");
        assert!(run.get("shard").is_none(), "{run}");
        // The single run's pictures of the first robot trials, from whichever shard drew them.
        let plans = std::fs::read_dir(merged.join("figures"))
            .unwrap()
            .filter(|e| {
                e.as_ref()
                    .unwrap()
                    .file_name()
                    .to_string_lossy()
                    .ends_with("_plan.png")
            })
            .count();
        assert_eq!(plans, 4, "n = {n}");
        assert!(merged.join("report.md").exists() && merged.join("summary.json").exists());
    }
}

/// A campaign of two scenes (laser and stereo grasp points, both planners) in `dir`.
fn small_campaign(dir: &Path, name: &str) -> PathBuf {
    let path = dir.join(format!("{name}.toml"));
    let text = format!(
        "name = \"{name}\"\nseed = 5\nscenes = [\"{}\", \"{}\"]\n[points]\nmodalities = [\"laser\", \"stereo\"]\nplanners = [\"paper\", \"centroid_axis\"]\n",
        root().join("scenes/paper/s03.toml").display(),
        root().join("scenes/paper/s14.toml").display()
    );
    std::fs::write(&path, text).unwrap();
    path
}

/// Exit 2 with a message holding every one of `needles`.
fn refused(o: &Output, needles: &[&str]) {
    let t = text(o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    for n in needles {
        assert!(t.contains(n), "{n:?} not in: {t}");
    }
}

#[test]
fn missing_doubled_foreign_unfinished_and_overlapping_shards_are_refused() {
    let work = tempfile::tempdir().unwrap();
    let w = work.path();
    let campaign = small_campaign(w, "small");
    // Three shards of two scenes: one of them is empty, and merges as such.
    let dirs: Vec<PathBuf> = (1..=3).map(|k| w.join(format!("s{k}"))).collect();
    for (k, dir) in dirs.iter().enumerate() {
        shard(&campaign, k + 1, 3, dir, &[]);
    }
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            campaign.to_str().unwrap(),
            "--out",
            w.join("single").to_str().unwrap(),
        ],
        &root(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let o = merge(&w.join("merged"), &dirs);
    assert!(o.status.success(), "{}", text(&o));
    check_exact(&w.join("merged"), &w.join("single"));
    assert_eq!(
        without_timings(&w.join("merged/trials.csv")),
        without_timings(&w.join("single/trials.csv"))
    );
    let rows = |d: &Path| {
        std::fs::read_to_string(d.join("trials.csv"))
            .unwrap()
            .lines()
            .count()
            - 1
    };
    assert_eq!(dirs.iter().filter(|d| rows(d) == 0).count(), 1, "one empty shard");
    // A second merge into the same folder needs --force.
    refused(&merge(&w.join("merged"), &dirs), &["--force"]);

    let (d1, d2, d3) = (dirs[0].clone(), dirs[1].clone(), dirs[2].clone());
    // Missing: 2 of 3 shards.
    refused(
        &merge(&w.join("m1"), &[d1.clone(), d3.clone()]),
        &["missing: 2/3"],
    );
    // Doubled: a shard given twice.
    refused(
        &merge(&w.join("m2"), &[d1.clone(), d2.clone(), d3.clone(), d2.clone()]),
        &["twice", "2/3", d2.to_str().unwrap()],
    );
    // Foreign: the same campaign with another seed, and another campaign file.
    let reseeded = w.join("reseeded");
    shard(&campaign, 2, 3, &reseeded, &["--seed", "6"]);
    refused(
        &merge(&w.join("m3"), &[d1.clone(), reseeded.clone(), d3.clone()]),
        &["the seed differs (5 vs 6)", reseeded.to_str().unwrap()],
    );
    let other = small_campaign(w, "other");
    let foreign = w.join("foreign");
    shard(&other, 2, 3, &foreign, &[]);
    refused(
        &merge(&w.join("m4"), &[d1.clone(), foreign.clone(), d3.clone()]),
        &[
            "different campaigns: the campaign file differs",
            foreign.to_str().unwrap(),
        ],
    );
    // Of another N.
    let of_two = w.join("of_two");
    shard(&campaign, 2, 2, &of_two, &[]);
    refused(
        &merge(&w.join("m5"), &[d1.clone(), of_two.clone(), d3.clone()]),
        &["N differs", of_two.to_str().unwrap()],
    );
    // A whole campaign's folder is no shard.
    refused(
        &merge(&w.join("m6"), &[d1.clone(), w.join("single"), d3.clone()]),
        &["a whole campaign's", "single"],
    );

    // The non-empty shards: one loses its last row (a killed shard), one gets another's row.
    let full: Vec<&PathBuf> = dirs.iter().filter(|d| rows(d) > 0).collect();
    let (a, b) = (full[0], full[1]);
    let copy = |from: &Path, to: &Path| {
        std::fs::create_dir_all(to).unwrap();
        for name in ["trials.csv", "run.json"] {
            std::fs::copy(from.join(name), to.join(name)).unwrap();
        }
    };
    let cut = w.join("cut");
    copy(a, &cut);
    let text_a = std::fs::read_to_string(a.join("trials.csv")).unwrap();
    let mut lines: Vec<&str> = text_a.lines().collect();
    lines.pop();
    std::fs::write(cut.join("trials.csv"), lines.join("\n") + "\n").unwrap();
    let with_cut: Vec<PathBuf> = dirs
        .iter()
        .map(|d| if d == a { cut.clone() } else { d.clone() })
        .collect();
    refused(
        &merge(&w.join("m7"), &with_cut),
        &["did not finish", "--resume", "cut"],
    );
    // A trial in two shards: a's last row replaced by b's first (the row count stays right).
    let overlap = w.join("overlap");
    copy(a, &overlap);
    let text_b = std::fs::read_to_string(b.join("trials.csv")).unwrap();
    lines.push(text_b.lines().nth(1).unwrap());
    std::fs::write(overlap.join("trials.csv"), lines.join("\n") + "\n").unwrap();
    let with_overlap: Vec<PathBuf> = dirs
        .iter()
        .map(|d| if d == a { overlap.clone() } else { d.clone() })
        .collect();
    refused(
        &merge(&w.join("m8"), &with_overlap),
        &["also in shard", "overlap"],
    );
    // A bad --shard is refused before anything runs.
    let o = graspsim(
        &[
            "campaign",
            "--campaign",
            campaign.to_str().unwrap(),
            "--out",
            w.join("bad").to_str().unwrap(),
            "--shard",
            "4/3",
        ],
        &root(),
    );
    refused(&o, &["K/N", "4/3"]);
}

//! The gripper comparison of a campaign with `[robot] grippers`: the lift-and-hold rate of each
//! gripper (overall and per object), the objects too wide for each, and paired exact McNemar
//! tests between every two grippers on identical trials.
//!
//! Definitions (the keys of `summary.json`):
//! * `grippers.<gripper>.table3_overall`: fraction of the robot trials of planner `paper` with
//!   modality `both` run with that gripper whose outcome is `success` (Table 3's rule);
//!   `grippers.<gripper>.per_object.<Name>` the same per object; `no_fit_objects` the objects
//!   whose trials with that gripper all ended before any motion because the hand does not fit
//!   ([`hand_refused`]). Each rate with its `{k, n}` in `counts`.
//! * `gripper_pairs`: for every two grippers A, B (in the campaign's order) the trials of the same
//!   scene, object, modality, planner and repetition (same cloud, same seeds) run with both: how
//!   many only A held (`only_a`), only B (`only_b`), and the exact McNemar p-values: two-sided
//!   (`p`, min(1, 2 P(X ≥ max(only_a, only_b))), X ~ Bin(only_a + only_b, ½)) and one-sided each
//!   way.
//!
//! With grippers, the classic tables (Table 3, the planner comparison, the outcome counts) are of
//! the campaign's first gripper ([`main_gripper`]), so that they hold one trial per identity as a
//! campaign without grippers does; this comparison holds them all.

use crate::campaign::record::TrialRecord;
use crate::campaign::spec::{Modality, TrialKind};
use crate::exec::Outcome;
use crate::report::check::mcnemar_p;
use crate::report::summary::{Count, PAPER_PLANNER, Summary, counts_as_success};
use crate::world::scene::object_kind;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};

/// One gripper's rates (planner `paper`, modality `both`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GripperRates {
    /// All objects pooled.
    pub table3_overall: Option<f64>,
    /// Per object (library name).
    pub per_object: BTreeMap<String, Option<f64>>,
    /// Objects whose trials with this gripper were all refused for the hand ([`hand_refused`]).
    pub no_fit_objects: Vec<String>,
}

/// Two grippers compared on the same trials (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GripperPair {
    /// The first gripper (earlier in the campaign's list).
    pub a: String,
    /// The second gripper.
    pub b: String,
    /// Trials run with both.
    pub n: u64,
    /// Trials only `a` lifted and held.
    pub only_a: u64,
    /// Trials only `b` lifted and held.
    pub only_b: u64,
    /// Two-sided exact McNemar p-value.
    pub p: f64,
    /// One-sided: P(X ≥ only_a), small when `a` is better.
    pub p_a_better: f64,
    /// One-sided: P(X ≥ only_b), small when `b` is better.
    pub p_b_better: f64,
}

/// The grippers of `records` in the order of their first row (the campaign's list order).
pub(crate) fn gripper_order(records: &[TrialRecord]) -> Vec<String> {
    let mut order: Vec<String> = Vec::new();
    let mut rows: Vec<&TrialRecord> = records.iter().filter(|r| r.gripper.is_some()).collect();
    rows.sort_by_key(|r| r.trial);
    for r in rows {
        if let Some(g) = &r.gripper
            && !order.contains(g)
        {
            order.push(g.clone());
        }
    }
    order
}

/// The gripper of the classic tables: the first of [`gripper_order`], `None` without grippers.
pub(crate) fn main_gripper(records: &[TrialRecord]) -> Option<String> {
    gripper_order(records).into_iter().next()
}

/// The rows of the classic tables: every row of a campaign without grippers; with grippers the
/// grasp-point rows and the robot rows of [`main_gripper`].
pub(crate) fn classic_records(records: &[TrialRecord]) -> Cow<'_, [TrialRecord]> {
    match main_gripper(records) {
        None => Cow::Borrowed(records),
        Some(main) => Cow::Owned(
            records
                .iter()
                .filter(|r| r.gripper.as_deref().is_none_or(|g| g == main))
                .cloned()
                .collect(),
        ),
    }
}

/// Whether a trial ended before any motion because the hand does not fit the object: `too_wide`
/// (the planned contact pair is wider than the opening), or `no_feasible_grasp` with the
/// planner's reason `too_wide` or `no_gripper_fit` (the open hand's model collides with the object
/// or its neighbours at every centre shift, as it does around an object wider than the opening:
/// the paper's rule often plans a short chord of a round body, narrower than the body itself).
pub fn hand_refused(r: &TrialRecord) -> bool {
    use crate::grasp::InfeasibleReason;
    r.outcome == Outcome::TooWide
        || (r.outcome == Outcome::NoFeasibleGrasp
            && matches!(
                r.reason,
                Some(InfeasibleReason::TooWide | InfeasibleReason::NoGripperFit)
            ))
}

/// Whether `r` is in the per-gripper rates: a robot trial of planner `paper` with modality `both`
/// that names a gripper.
fn compared(r: &TrialRecord) -> bool {
    r.kind == TrialKind::Robot
        && r.planner == PAPER_PLANNER
        && r.modality == Modality::Both
        && r.gripper.is_some()
}

/// The summary keys a compared row counts in: its gripper's overall and per-object rate.
pub(crate) fn rate_keys(r: &TrialRecord) -> Vec<String> {
    match (&r.gripper, compared(r)) {
        (Some(g), true) => vec![
            format!("grippers.{g}.table3_overall"),
            format!("grippers.{g}.per_object.{}", object_kind(&r.object)),
        ],
        _ => Vec::new(),
    }
}

/// Every gripper's rates, with their counts added to `counts` (see the module docs).
pub(crate) fn gripper_rates(
    records: &[TrialRecord],
    counts: &mut BTreeMap<String, Count>,
) -> BTreeMap<String, GripperRates> {
    // Per gripper: overall count, per-object counts, objects the hand fit at least once.
    type Tally = (Count, BTreeMap<String, Count>, BTreeSet<String>);
    let mut per: BTreeMap<String, Tally> = BTreeMap::new();
    for r in records.iter().filter(|r| compared(r)) {
        let Some(g) = &r.gripper else { continue };
        let (overall, objects, fit_once) = per.entry(g.clone()).or_default();
        let ok = counts_as_success(r);
        overall.add(ok);
        let object = object_kind(&r.object).to_string();
        objects.entry(object.clone()).or_default().add(ok);
        if !hand_refused(r) {
            fit_once.insert(object);
        }
    }
    per.into_iter()
        .map(|(g, (overall, objects, fit_once))| {
            counts.insert(format!("grippers.{g}.table3_overall"), overall);
            for (o, c) in &objects {
                counts.insert(format!("grippers.{g}.per_object.{o}"), *c);
            }
            let rates = GripperRates {
                table3_overall: overall.rate(),
                per_object: objects.iter().map(|(o, c)| (o.clone(), c.rate())).collect(),
                no_fit_objects: objects
                    .keys()
                    .filter(|o| !fit_once.contains(*o))
                    .cloned()
                    .collect(),
            };
            (g, rates)
        })
        .collect()
}

/// The two-sided exact McNemar p-value of `b` and `c` discordant trials.
fn mcnemar_two_sided(b: u64, c: u64) -> f64 {
    (2.0 * mcnemar_p(b.max(c), b.min(c))).min(1.0)
}

/// Every two grippers compared on the trials both ran (see the module docs), in the campaign's
/// gripper order.
pub fn gripper_pairs(records: &[TrialRecord]) -> Vec<GripperPair> {
    type Key<'r> = (&'r str, &'r str, Modality, &'r str, u32);
    let order = gripper_order(records);
    let mut by_gripper: BTreeMap<&str, BTreeMap<Key<'_>, bool>> = BTreeMap::new();
    for r in records.iter().filter(|r| compared(r)) {
        let Some(g) = r.gripper.as_deref() else { continue };
        let key = (
            r.scene.as_str(),
            r.object.as_str(),
            r.modality,
            r.planner.as_str(),
            r.repetition,
        );
        by_gripper.entry(g).or_default().insert(key, counts_as_success(r));
    }
    let empty = BTreeMap::new();
    let mut out = Vec::new();
    for (i, a) in order.iter().enumerate() {
        for b in &order[i + 1..] {
            let ta = by_gripper.get(a.as_str()).unwrap_or(&empty);
            let tb = by_gripper.get(b.as_str()).unwrap_or(&empty);
            let (mut n, mut only_a, mut only_b) = (0, 0, 0);
            for (key, &sa) in ta {
                let Some(&sb) = tb.get(key) else { continue };
                n += 1;
                only_a += u64::from(sa && !sb);
                only_b += u64::from(sb && !sa);
            }
            out.push(GripperPair {
                a: a.clone(),
                b: b.clone(),
                n,
                only_a,
                only_b,
                p: mcnemar_two_sided(only_a, only_b),
                p_a_better: mcnemar_p(only_a, only_b),
                p_b_better: mcnemar_p(only_b, only_a),
            });
        }
    }
    out
}

/// The report's gripper section (empty without grippers): the per-gripper Table 3, the
/// per-object × gripper table and the paired tests.
pub(crate) fn render_markdown(s: &Summary, records: &[TrialRecord]) -> String {
    use crate::report::paper::ordered_objects;
    use crate::report::tables::rate_cell;
    use std::fmt::Write;
    let order: Vec<String> = gripper_order(records)
        .into_iter()
        .filter(|g| s.grippers.contains_key(g))
        .collect();
    if order.is_empty() {
        return String::new();
    }
    let mut md = String::from("## Grippers compared on the same trials\n\n");
    let _ = writeln!(
        md,
        "Robot trials of planner `{PAPER_PLANNER}` with modality `both`, each run with every gripper: \
         the same cloud and seeds, the plan made for that gripper's hand. Table 3 and the planner \
         comparison above are of `{}`, the campaign's first gripper.\n",
        order[0]
    );
    let _ = writeln!(md, "### Table 3 per gripper\n");
    let _ = writeln!(
        md,
        "| Gripper | Grasp rate (sim) | Objects it never fit (too_wide, no_gripper_fit) |"
    );
    let _ = writeln!(md, "|---|---:|---|");
    for g in &order {
        let too_wide = &s.grippers[g].no_fit_objects;
        let _ = writeln!(
            md,
            "| `{g}` | {} | {} |",
            rate_cell(s.counts.get(&format!("grippers.{g}.table3_overall"))),
            if too_wide.is_empty() {
                "none".to_string()
            } else {
                too_wide.join(", ")
            }
        );
    }
    let _ = writeln!(md, "\n### Per object and gripper\n");
    let _ = write!(md, "| Object |");
    for g in &order {
        let _ = write!(md, " `{g}` |");
    }
    let _ = write!(md, "\n|---|");
    for _ in &order {
        let _ = write!(md, "---:|");
    }
    md.push('\n');
    let objects = ordered_objects(s.grippers.values().flat_map(|r| r.per_object.keys()));
    for o in objects {
        let _ = write!(md, "| {o} |");
        for g in &order {
            let _ = write!(
                md,
                " {} |",
                rate_cell(s.counts.get(&format!("grippers.{g}.per_object.{o}")))
            );
        }
        md.push('\n');
    }
    let _ = writeln!(
        md,
        "\n### Paired tests between grippers (exact McNemar)\n\n\
         | A | B | paired trials | only A | only B | p (two-sided) | p (A better) | p (B better) |\n\
         |---|---|---:|---:|---:|---:|---:|---:|"
    );
    for p in &s.gripper_pairs {
        let _ = writeln!(
            md,
            "| `{}` | `{}` | {} | {} | {} | {:.4} | {:.4} | {:.4} |",
            p.a, p.b, p.n, p.only_a, p.only_b, p.p, p.p_a_better, p.p_b_better
        );
    }
    md.push('\n');
    md
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::campaign::spec::{SceneRef, TrialSpec};

    fn row(trial: usize, object: &str, gripper: &str, outcome: Outcome) -> TrialRecord {
        let spec = TrialSpec {
            trial,
            kind: TrialKind::Robot,
            scene: SceneRef::File("s.toml".into()),
            scene_name: format!("s{}", trial / 3),
            object: object.into(),
            modality: Modality::Both,
            planner: PAPER_PLANNER.into(),
            repetition: 0,
            seed: 1,
            exec_seed: 2,
            calibration_seed: 3,
            gripper: Some(gripper.into()),
        };
        TrialRecord::new(&spec, outcome)
    }

    #[test]
    fn pairs_count_the_discordant_trials_of_the_same_identity() {
        use Outcome::{Missed, Success, TooWide};
        // Three grippers (listed a, b, c) on four scenes: a holds 3, b 1, c 0 (all too wide).
        let outcomes = [
            [Success, Success, TooWide],
            [Success, Missed, TooWide],
            [Success, Missed, TooWide],
            [Missed, Missed, TooWide],
        ];
        let mut records = Vec::new();
        for (scene, per) in outcomes.iter().enumerate() {
            for (i, (g, o)) in ["a", "b", "c"].iter().zip(per).enumerate() {
                records.push(row(scene * 3 + i, "Box", g, *o));
            }
        }
        assert_eq!(gripper_order(&records), ["a", "b", "c"]);
        let mut counts = BTreeMap::new();
        let rates = gripper_rates(&records, &mut counts);
        assert_eq!(counts["grippers.a.table3_overall"], Count { k: 3, n: 4 });
        assert_eq!(rates["c"].no_fit_objects, ["Box"]);
        assert!(rates["a"].no_fit_objects.is_empty());
        let pairs = gripper_pairs(&records);
        assert_eq!(pairs.len(), 3);
        let ab = &pairs[0];
        assert_eq!(
            (ab.a.as_str(), ab.b.as_str(), ab.n, ab.only_a, ab.only_b),
            ("a", "b", 4, 2, 0)
        );
        assert!((ab.p_a_better - 0.25).abs() < 1e-12 && (ab.p - 0.5).abs() < 1e-12);
        assert_eq!(ab.p_b_better, 1.0);
        let ac = &pairs[1];
        assert_eq!((ac.only_a, ac.only_b), (3, 0));
        assert!((ac.p - 0.25).abs() < 1e-12);
        // The classic tables keep the first gripper's rows only.
        assert!(
            classic_records(&records)
                .iter()
                .all(|r| r.gripper.as_deref() == Some("a"))
        );
    }
}

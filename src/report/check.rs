//! `graspsim check`: did a run lose successes against a baseline?
//!
//! # What is compared
//! The documented rates of `summary.json` (`table2.*`, `table3.*` and `planners.*`, see
//! `documented_rates`), each with the `{k, n}` beside it in `counts`. Both summaries are first
//! validated ([`validate`]): every rate in [0, 1], k ≤ n, each documented rate equal to its k/n;
//! a malformed summary is an error naming the key (the CLI exits 2).
//!
//! # Paired (the same trials)
//! When both runs hold `trials.csv` of the same campaign (same [`RunMeta::campaign_hash`], seed
//! and trial identities), the trials are compared one by one ([`Comparison::Paired`]). A trial that
//! was a success in the baseline and is not now is *lost*, the reverse *gained* (success as
//! `counts_as_success` defines it). Per rate the discordant counts give an exact one-sided
//! McNemar p-value: P(X ≥ lost) for X ~ Bin(lost + gained, ½) (`mcnemar_p`).
//! * [`Mode::Exact`] fails on any lost success (the campaign is deterministic, so any change is
//!   real).
//! * [`Mode::Default`] fails when a rate's p < `ALPHA`, or when a rate with n ≤
//!   `SMALL_N` lost any success (too few trials for the test to ever reach p < α).
//!
//! # Unpaired (other campaign or seed)
//! Each rate is tested with Fisher's exact one-sided test on the two counts (`fisher_lower_p`):
//! the probability, given both margins, of the current count being this low or lower. Default:
//! fail at p < α; exact: fail on any rate below its baseline rate.
//!
//! # Power
//! `paired_detectable` and `unpaired_detectable`: the smallest drop each comparison detects at
//! the rate's n, so that a user knows how many repetitions a claim needs.
//!
//! Improvements never fail. A baseline rate missing from the current run fails.

use crate::campaign::record::TrialRecord;
use crate::error::{Error, Result};
use crate::report::summary::{Count, ModalityRates, RunMeta, Summary, counts_as_success, rate_members};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// One-sided significance level of the default check.
pub(crate) const ALPHA: f64 = 0.025;
/// Rates with at most this many trials fail the default check on any lost success (paired).
pub(crate) const SMALL_N: u64 = 10;
/// Largest difference allowed between a documented rate and its k/n (JSON round trip).
const RATE_EPS: f64 = 1e-9;

/// How strict the check is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Mode {
    /// Any lost success (paired) or any lower rate (unpaired) fails.
    Exact,
    /// Statistical: p < `ALPHA`, or (paired) any lost success in a rate with n ≤ `SMALL_N`.
    Default,
}

/// Every documented rate of `s` by its dotted key (the same keys as `counts`), null when no trial ran.
pub(crate) fn documented_rates(s: &Summary) -> Vec<(String, Option<f64>)> {
    let mut out = Vec::new();
    let modal = |out: &mut Vec<(String, Option<f64>)>, prefix: &str, r: &ModalityRates| {
        for m in crate::sensor::Modality::ALL {
            out.push((format!("{prefix}.{m}"), r.get(m)));
        }
    };
    for (object, r) in &s.table2.per_object {
        modal(&mut out, &format!("table2.per_object.{object}"), r);
    }
    modal(&mut out, "table2.overall", &s.table2.overall);
    for (object, r) in &s.table3.per_object {
        out.push((format!("table3.per_object.{object}"), *r));
    }
    out.push(("table3.overall".into(), s.table3.overall));
    out.push((
        "table3.overall_without_too_large".into(),
        s.table3.overall_without_too_large,
    ));
    for (name, p) in &s.planners {
        modal(
            &mut out,
            &format!("planners.{name}.table2_overall"),
            &p.table2_overall,
        );
        out.push((format!("planners.{name}.table3_overall"), p.table3_overall));
        out.push((
            format!("planners.{name}.table3_overall_without_too_large"),
            p.table3_overall_without_too_large,
        ));
    }
    for (name, g) in &s.grippers {
        out.push((format!("grippers.{name}.table3_overall"), g.table3_overall));
        for (object, r) in &g.per_object {
            out.push((format!("grippers.{name}.per_object.{object}"), *r));
        }
    }
    out
}

/// The documented rates of `s` with their counts, after checking that they agree.
///
/// # Errors
/// [`Error::Invalid`] naming `path` and the key when a rate is outside [0, 1] or not finite, a
/// count has k > n, a documented rate has no count, or a rate differs from its k/n (or is null
/// with n > 0, or set with n = 0).
pub fn validate(s: &Summary, path: &Path) -> Result<BTreeMap<String, Count>> {
    for (key, c) in &s.counts {
        // Bounded before anything loops over a count (issue 28: n = 1e18 ran for ever).
        if c.n > MAX_COUNT {
            return Err(Error::invalid(
                path,
                format!("counts.{key}"),
                format!(
                    "n ≤ {MAX_COUNT} (a campaign has at most that many trials), found n = {}",
                    c.n
                ),
            ));
        }
        if c.k > c.n {
            return Err(Error::invalid(
                path,
                format!("counts.{key}"),
                format!("k ≤ n, found k = {} > n = {}", c.k, c.n),
            ));
        }
    }
    let mut rates = BTreeMap::new();
    for (key, rate) in documented_rates(s) {
        let count = s.counts.get(&key).copied().ok_or_else(|| {
            Error::invalid(path, &key, "a count beside the rate (counts.<key>), found none")
        })?;
        match (rate, count.rate()) {
            (Some(r), _) if !(r.is_finite() && (0.0..=1.0).contains(&r)) => {
                return Err(Error::invalid(path, &key, format!("a rate in [0, 1], found {r}")));
            }
            (Some(r), Some(q)) if (r - q).abs() > RATE_EPS => {
                return Err(Error::invalid(
                    path,
                    &key,
                    format!(
                        "the rate k/n = {}/{} = {q:.6} of its count, found {r}",
                        count.k, count.n
                    ),
                ));
            }
            (Some(r), None) => {
                return Err(Error::invalid(
                    path,
                    &key,
                    format!("null (its count has n = 0), found {r}"),
                ));
            }
            (None, Some(q)) => {
                return Err(Error::invalid(
                    path,
                    &key,
                    format!("the rate {q:.6} of its count {}/{}, found null", count.k, count.n),
                ));
            }
            _ => {}
        }
        rates.insert(key, count);
    }
    if let Some(key) = s.counts.keys().find(|k| !rates.contains_key(*k)) {
        return Err(Error::invalid(
            path,
            format!("counts.{key}"),
            "only counts of documented rates (table2.*, table3.*, planners.*, grippers.*, each beside \
             its rate), \
             found a key no rate of this summary has",
        ));
    }
    Ok(rates)
}

/// The largest `n` a count may have: a campaign's most trials ([`crate::campaign::MAX_TRIALS`]).
pub(crate) const MAX_COUNT: u64 = crate::campaign::MAX_TRIALS;

/// Above this many terms or trials the tests use Stirling's series for ln C(n, k), sum Fisher's
/// tail only while its terms matter and search the detectable drop by bisection, so that a
/// count up to [`MAX_COUNT`] is checked in well under a second per rate; at or below it they are
/// computed term by term as always (the same numbers as before).
const LARGE: u64 = 10_000;

/// ln C(n, k): term by term up to [`LARGE`] terms, else from [`ln_factorial`].
fn ln_choose(n: u64, k: u64) -> f64 {
    let k = k.min(n - k);
    if k > LARGE {
        return ln_factorial(n) - ln_factorial(k) - ln_factorial(n - k);
    }
    (0..k)
        .map(|i| ((n - i) as f64).ln() - ((i + 1) as f64).ln())
        .sum()
}

/// ln n!: the sum of logarithms below 16, else Stirling's series to the n⁻⁵ term (relative error
/// below 1e-15 there).
fn ln_factorial(n: u64) -> f64 {
    if n < 16 {
        return (2..=n).map(|i| (i as f64).ln()).sum();
    }
    let x = n as f64;
    x * x.ln() - x + 0.5 * (2.0 * std::f64::consts::PI * x).ln() + 1.0 / (12.0 * x)
        - 1.0 / (360.0 * x.powi(3))
        + 1.0 / (1260.0 * x.powi(5))
}

/// P(X ≥ b) for X ~ Bin(n, ½): 1 when b = 0, 0 when b > n.
pub(crate) fn binomial_half_tail(b: u64, n: u64) -> f64 {
    if b == 0 {
        return 1.0;
    }
    let ln_half = -(n as f64) * std::f64::consts::LN_2;
    (b..=n)
        .map(|i| (ln_choose(n, i) + ln_half).exp())
        .sum::<f64>()
        .min(1.0)
}

/// Exact one-sided McNemar p-value for `lost` successes and `gained` ones on the same trials:
/// P(X ≥ lost), X ~ Bin(lost + gained, ½) (1 when nothing was lost).
pub(crate) fn mcnemar_p(lost: u64, gained: u64) -> f64 {
    binomial_half_tail(lost, lost + gained)
}

/// Fisher's exact one-sided p-value that `current` is lower than `baseline`: with both margins
/// fixed, P(current successes ≤ current.k) under the hypergeometric law. 1 when either n is 0.
pub(crate) fn fisher_lower_p(current: Count, baseline: Count) -> f64 {
    if current.n == 0 || baseline.n == 0 {
        return 1.0;
    }
    let total = current.n + baseline.n;
    let successes = current.k + baseline.k;
    let lo = successes.saturating_sub(baseline.n);
    let hi = current.k.min(successes);
    if lo > hi {
        return 0.0;
    }
    let ln_denom = ln_choose(total, current.n);
    // The first term in full, each next one from the last (the ratio of consecutive
    // hypergeometric terms, in logs): linear in the terms, where a binomial coefficient per term
    // made it quadratic (a 100 000-trial report took minutes).
    let failures = total - successes;
    let mut ln_term = ln_choose(successes, lo) + ln_choose(failures, current.n - lo) - ln_denom;
    let mut sum = ln_term.exp();
    for x in lo..hi {
        ln_term += ((successes - x) as f64).ln() + ((current.n - x) as f64).ln()
            - ((x + 1) as f64).ln()
            - ((failures + x + 1 - current.n) as f64).ln();
        sum += ln_term.exp();
    }
    sum.min(1.0)
}

/// The smallest number of lost successes, with none gained, that the paired default check fails
/// on for a rate of `n` trials of which `k` were baseline successes: 1 when n ≤ [`SMALL_N`], else
/// the smallest b with ½ᵇ < [`ALPHA`] (6); `None` when the baseline has fewer successes to lose.
pub(crate) fn paired_detectable(k: u64, n: u64) -> Option<u64> {
    let need = if n <= SMALL_N {
        1
    } else {
        (1..=n).find(|&b| mcnemar_p(b, 0) < ALPHA)?
    };
    (need <= k).then_some(need)
}

/// The smallest drop in k at the same n that Fisher's test flags at p < [`ALPHA`] against
/// `baseline`; `None` when even k = 0 would not be flagged.
pub(crate) fn unpaired_detectable(baseline: Count) -> Option<u64> {
    let flagged = |d: u64| {
        let current = Count {
            k: baseline.k - d,
            n: baseline.n,
        };
        fisher_lower_p(current, baseline) < ALPHA
    };
    if baseline.k <= LARGE {
        return (1..=baseline.k).find(|&d| flagged(d));
    }
    // The p-value falls as the drop grows: bisect for the smallest flagged drop.
    if !flagged(baseline.k) {
        return None;
    }
    let (mut lo, mut hi) = (0, baseline.k); // not flagged at lo (or lo = 0), flagged at hi
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if flagged(mid) { hi = mid } else { lo = mid }
    }
    Some(hi)
}

/// One trial whose success changed between the baseline and the current run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialChange {
    /// Trial index.
    pub trial: usize,
    /// `grasp_points` or `robot`.
    pub kind: String,
    /// Scene name.
    pub scene: String,
    /// Target object.
    pub object: String,
    /// Sensor modality.
    pub modality: String,
    /// Planner.
    pub planner: String,
    /// Gripper (a campaign with `[robot] grippers`; absent: the default hand).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gripper: Option<String>,
    /// Repetition.
    pub repetition: u32,
    /// True when a success was lost (a regression), false when one was gained.
    pub lost: bool,
    /// The baseline's outcome (and `points_ok`).
    pub old_outcome: String,
    /// The current outcome (and `points_ok`).
    pub new_outcome: String,
    /// Centre error against the optimal grasp, mm: baseline, current.
    pub centre_error_mm: (Option<f64>, Option<f64>),
    /// Axis error against the optimal grasp, degrees: baseline, current.
    pub axis_error_deg: (Option<f64>, Option<f64>),
}

fn describe(r: &TrialRecord) -> String {
    format!("{} (points_ok {})", r.outcome.as_str(), r.points_ok)
}

/// One rate compared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RateCheck {
    /// The rate's dotted key.
    pub key: String,
    /// The baseline count.
    pub baseline: Count,
    /// The current count (`None`: the key is missing from the current run).
    pub current: Option<Count>,
    /// Paired: successes lost and gained on the same trials (`None` unpaired).
    pub discordant: Option<(u64, u64)>,
    /// One-sided p-value (McNemar paired, Fisher unpaired).
    pub p: f64,
    /// The smallest drop this comparison detects at this n (lost successes paired, drop in k
    /// unpaired); `None`: no drop is detectable.
    pub detectable: Option<u64>,
    /// Whether this rate fails the check.
    pub fails: bool,
}

/// Whether the trials could be paired.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Comparison {
    /// Same campaign, seed and trials: compared trial by trial.
    Paired,
    /// Not the same trials (the reason): compared by counts.
    Unpaired(String),
}

/// The result of a check.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckResult {
    /// How the runs were compared.
    pub comparison: Comparison,
    /// The mode used.
    pub mode: Mode,
    /// Every rate with n > 0 in the baseline, in key order.
    pub rates: Vec<RateCheck>,
    /// Paired: the trials that changed, lost successes first (then by trial).
    pub changes: Vec<TrialChange>,
}

impl CheckResult {
    /// True when no rate fails.
    pub fn passed(&self) -> bool {
        !self.rates.iter().any(|r| r.fails)
    }
}

/// One side of a comparison: a summary and, when present, its run meta and trial rows.
#[derive(Debug, Clone)]
pub struct Run {
    /// `summary.json`.
    pub summary: Summary,
    /// Where it was read from (for errors).
    pub summary_path: std::path::PathBuf,
    /// `run.json` (empty when absent).
    pub meta: RunMeta,
    /// `trials.csv` rows, when the file exists.
    pub records: Option<Vec<TrialRecord>>,
}

impl Run {
    /// Reads a results directory, or a `summary.json` with its directory's `run.json` and
    /// `trials.csv` when they exist.
    ///
    /// # Errors
    /// A file that exists but cannot be read or parsed.
    pub fn load(path: &Path) -> Result<Run> {
        let (dir, summary_path) = if path.is_dir() {
            (path.to_path_buf(), path.join(crate::report::SUMMARY_FILE))
        } else {
            let dir = path.parent().filter(|p| !p.as_os_str().is_empty());
            (dir.unwrap_or(Path::new(".")).to_path_buf(), path.to_path_buf())
        };
        let summary = Summary::load(&summary_path)?;
        let meta = crate::report::read_run_meta(&dir)?;
        let trials = crate::campaign::trials_path(&dir);
        let records = if trials.exists() {
            Some(crate::campaign::record::read_trials(&trials)?.records)
        } else {
            None
        };
        Ok(Run {
            summary,
            summary_path,
            meta,
            records,
        })
    }
}

/// Why `base` and `current` cannot be paired trial by trial, or `None` when they can.
pub(crate) fn unpairable(base: &Run, current: &Run) -> Option<String> {
    let (Some(b), Some(c)) = (&base.records, &current.records) else {
        return Some("one side has no trials.csv".into());
    };
    match (&base.meta.campaign_hash, &current.meta.campaign_hash) {
        (Some(x), Some(y)) if x == y => {}
        (Some(_), Some(_)) => return Some("the campaign files (after overrides) differ".into()),
        _ => return Some("a run.json records no campaign hash".into()),
    }
    if base.meta.seed != current.meta.seed {
        return Some(format!(
            "the seeds differ ({:?} and {:?})",
            base.meta.seed, current.meta.seed
        ));
    }
    if b.len() != c.len() {
        return Some(format!("{} and {} trials", b.len(), c.len()));
    }
    b.iter()
        .zip(c)
        .find(|(x, y)| x.identity() != y.identity())
        .map(|(x, y)| format!("trial identities differ: {} and {}", x.identity(), y.identity()))
}

/// Compares `current` with `base` (see the module docs).
///
/// # Errors
/// [`Error::Invalid`] when either summary fails [`validate`], or when paired trials disagree with
/// their own summary's counts (naming the summary and the key).
pub fn check(current: &Run, base: &Run, mode: Mode) -> Result<CheckResult> {
    let base_rates = validate(&base.summary, &base.summary_path)?;
    let cur_rates = validate(&current.summary, &current.summary_path)?;
    // A summary.json must count the trials.csv beside it, paired or not (issue 28: a summary of
    // another campaign beside the rows went unnoticed in the unpaired mode).
    let base_members = base
        .records
        .as_deref()
        .map(|b| members_matching(b, &base_rates, &base.summary_path))
        .transpose()?;
    let cur_members = current
        .records
        .as_deref()
        .map(|c| members_matching(c, &cur_rates, &current.summary_path))
        .transpose()?;
    match unpairable(base, current) {
        Some(reason) => Ok(check_unpaired(&cur_rates, &base_rates, mode, reason)),
        None => {
            let (b, c) = (
                base.records.as_deref().unwrap_or_default(),
                current.records.as_deref().unwrap_or_default(),
            );
            let (base_members, cur_members) =
                (base_members.unwrap_or_default(), cur_members.unwrap_or_default());
            Ok(check_paired(
                b,
                c,
                &base_members,
                &cur_members,
                &base_rates,
                &cur_rates,
                mode,
            ))
        }
    }
}

type Members = BTreeMap<String, Vec<(usize, bool)>>;

/// The rate members of `records`, checked against the summary's counts.
fn members_matching(
    records: &[TrialRecord],
    rates: &BTreeMap<String, Count>,
    path: &Path,
) -> Result<Members> {
    let members = rate_members(records);
    for (key, count) in rates {
        let m = members.get(key).map_or(&[][..], Vec::as_slice);
        let k = m.iter().filter(|(_, s)| *s).count() as u64;
        if (k, m.len() as u64) != (count.k, count.n) {
            return Err(Error::invalid(
                path,
                format!("counts.{key}"),
                format!(
                    "the count of the trials.csv beside it ({k}/{}), found {}/{}",
                    m.len(),
                    count.k,
                    count.n
                ),
            ));
        }
    }
    Ok(members)
}

fn check_unpaired(
    cur: &BTreeMap<String, Count>,
    base: &BTreeMap<String, Count>,
    mode: Mode,
    reason: String,
) -> CheckResult {
    let rates = base
        .iter()
        .filter(|(_, b)| b.n > 0)
        .map(|(key, &b)| {
            let current = cur.get(key).copied().filter(|c| c.n > 0);
            let (p, fails) = match current {
                None => (0.0, true),
                Some(c) => {
                    let p = fisher_lower_p(c, b);
                    let lower = (c.k as u128) * (b.n as u128) < (b.k as u128) * (c.n as u128);
                    (p, if mode == Mode::Exact { lower } else { p < ALPHA })
                }
            };
            RateCheck {
                key: key.clone(),
                baseline: b,
                current,
                discordant: None,
                p,
                detectable: unpaired_detectable(b),
                fails,
            }
        })
        .collect();
    CheckResult {
        comparison: Comparison::Unpaired(reason),
        mode,
        rates,
        changes: Vec::new(),
    }
}

fn check_paired(
    b: &[TrialRecord],
    c: &[TrialRecord],
    base_members: &Members,
    cur_members: &Members,
    base_rates: &BTreeMap<String, Count>,
    cur_rates: &BTreeMap<String, Count>,
    mode: Mode,
) -> CheckResult {
    let mut rates = Vec::new();
    for (key, &bc) in base_rates.iter().filter(|(_, c)| c.n > 0) {
        let current = cur_rates.get(key).copied().filter(|c| c.n > 0);
        let Some(cc) = current else {
            rates.push(RateCheck {
                key: key.clone(),
                baseline: bc,
                current: None,
                discordant: None,
                p: 0.0,
                detectable: paired_detectable(bc.k, bc.n),
                fails: true,
            });
            continue;
        };
        // Trials in the rate on both sides (a too-large object may enter or leave a rate).
        let now: BTreeMap<usize, bool> = cur_members.get(key).into_iter().flatten().copied().collect();
        let (mut lost, mut gained) = (0, 0);
        for (trial, was) in base_members.get(key).into_iter().flatten() {
            match now.get(trial) {
                Some(&is) if *was && !is => lost += 1,
                Some(&is) if !*was && is => gained += 1,
                _ => {}
            }
        }
        let p = mcnemar_p(lost, gained);
        let fails = match mode {
            Mode::Exact => lost > 0,
            Mode::Default => p < ALPHA || (lost > 0 && bc.n <= SMALL_N),
        };
        rates.push(RateCheck {
            key: key.clone(),
            baseline: bc,
            current: Some(cc),
            discordant: Some((lost, gained)),
            p,
            detectable: paired_detectable(bc.k, bc.n),
            fails,
        });
    }
    let mut changes: Vec<TrialChange> = b
        .iter()
        .zip(c)
        .filter(|(x, y)| counts_as_success(x) != counts_as_success(y))
        .map(|(x, y)| TrialChange {
            trial: x.trial,
            kind: x.kind.as_str().into(),
            scene: x.scene.clone(),
            object: x.object.clone(),
            modality: x.modality.to_string(),
            planner: x.planner.clone(),
            gripper: x.gripper.clone(),
            repetition: x.repetition,
            lost: counts_as_success(x),
            old_outcome: describe(x),
            new_outcome: describe(y),
            centre_error_mm: (x.centre_error_mm, y.centre_error_mm),
            axis_error_deg: (x.axis_error_deg, y.axis_error_deg),
        })
        .collect();
    changes.sort_by_key(|t| (!t.lost, t.trial));
    CheckResult {
        comparison: Comparison::Paired,
        mode,
        rates,
        changes,
    }
}

fn opt(v: Option<f64>, unit: &str) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.1} {unit}"))
}

/// The check as text: the changed trials (regressions first), then one line per rate with its
/// counts, discordant pairs, p-value and smallest detectable drop, then the verdict.
pub fn render_text(r: &CheckResult) -> String {
    use std::fmt::Write;
    let mut t = String::new();
    match &r.comparison {
        Comparison::Paired => {
            let _ = writeln!(t, "paired comparison: same campaign, seed and trials");
        }
        Comparison::Unpaired(why) => {
            let _ = writeln!(
                t,
                "NOT the same trials ({why}): unpaired comparison by counts (Fisher's exact, one-sided)"
            );
        }
    }
    for c in &r.changes {
        let _ = writeln!(
            t,
            "{} trial {} {} {} {} {} {}{} rep {}: {} -> {}; centre error {} -> {}, axis error {} -> {}",
            if c.lost { "LOST  " } else { "GAINED" },
            c.trial,
            c.kind,
            c.object,
            c.scene,
            c.modality,
            c.planner,
            c.gripper
                .as_ref()
                .map(|g| format!(" gripper {g}"))
                .unwrap_or_default(),
            c.repetition,
            c.old_outcome,
            c.new_outcome,
            opt(c.centre_error_mm.0, "mm"),
            opt(c.centre_error_mm.1, "mm"),
            opt(c.axis_error_deg.0, "deg"),
            opt(c.axis_error_deg.1, "deg"),
        );
    }
    for rate in &r.rates {
        let cur = rate
            .current
            .map_or_else(|| "missing".into(), |c| format!("{}/{}", c.k, c.n));
        let disc = rate
            .discordant
            .map_or_else(String::new, |(l, g)| format!(", lost {l} gained {g}"));
        let det = rate.detectable.map_or_else(
            || "no drop detectable at this n".into(),
            |d| format!("detects a drop of {d}"),
        );
        let _ = writeln!(
            t,
            "{} {}: baseline {}/{}, now {cur}{disc}, p = {:.4}; {det}",
            if rate.fails { "FAIL" } else { "ok  " },
            rate.key,
            rate.baseline.k,
            rate.baseline.n,
            rate.p
        );
    }
    let failed = r.rates.iter().filter(|x| x.fails).count();
    let lost = r.changes.iter().filter(|c| c.lost).count();
    let _ = writeln!(
        t,
        "{} rates compared ({:?} mode), {failed} failed; {lost} trials lost a success, {} gained one",
        r.rates.len(),
        r.mode,
        r.changes.len() - lost
    );
    t
}

/// The report's section on power: per documented rate of `s` with trials, the smallest drop a
/// paired check (same trials) and an unpaired one (Fisher, same n) would detect.
pub(crate) fn render_power_markdown(s: &Summary) -> String {
    use std::fmt::Write;
    let mut md = String::new();
    let _ = writeln!(md, "## What the regression check can detect\n");
    let _ = writeln!(
        md,
        "Per rate, the smallest drop `graspsim check` flags at this n (one-sided, α = {ALPHA}). \
         Paired (the same trials re-run): lost successes with none gained (any loss when n ≤ {SMALL_N}). \
         Unpaired (another seed or campaign, Fisher's exact test at the same n): successes fewer. \
         More n comes from `[points] repetitions`, `[robot] repetitions` or scenes/random.toml.\n"
    );
    let _ = writeln!(md, "| rate | k/n | paired | unpaired |\n|---|---|---|---|");
    let show = |d: Option<u64>| d.map_or_else(|| "none".into(), |d| d.to_string());
    for (key, _) in documented_rates(s) {
        let Some(c) = s.counts.get(&key).copied().filter(|c| c.n > 0) else {
            continue;
        };
        let _ = writeln!(
            md,
            "| {key} | {}/{} | {} | {} |",
            c.k,
            c.n,
            show(paired_detectable(c.k, c.n)),
            show(unpaired_detectable(c))
        );
    }
    md.push('\n');
    md
}

/// Paired comparison of each planner with planner `paper` on the same trials (same kind, scene,
/// object, modality and repetition): per rate family (Table 2 per modality, Table 3), the trials
/// only `paper` got right (`a`), those only the other planner got right (`b`), and the exact
/// one-sided McNemar p-values of "the other planner is worse" (P(X ≥ a), X ~ Bin(a + b, ½)) and
/// "better" (P(X ≥ b)). One row per planner and family with at least one paired trial.
pub fn planner_pairs(records: &[TrialRecord]) -> Vec<PlannerPair> {
    use crate::campaign::spec::TrialKind;
    use crate::report::summary::PAPER_PLANNER;
    type Key<'r> = (TrialKind, &'r str, &'r str, crate::sensor::Modality, u32);
    fn key(r: &TrialRecord) -> Key<'_> {
        (
            r.kind,
            r.scene.as_str(),
            r.object.as_str(),
            r.modality,
            r.repetition,
        )
    }
    let paper: BTreeMap<Key<'_>, bool> = records
        .iter()
        .filter(|r| r.planner == PAPER_PLANNER)
        .map(|r| (key(r), counts_as_success(r)))
        .collect();
    let mut rows: BTreeMap<(String, String), (u64, u64, u64)> = BTreeMap::new();
    for r in records.iter().filter(|r| r.planner != PAPER_PLANNER) {
        let Some(&p) = paper.get(&key(r)) else { continue };
        let family = match r.kind {
            TrialKind::GraspPoints => format!("table2_overall.{}", r.modality),
            TrialKind::Robot if r.modality == crate::sensor::Modality::Both => "table3_overall".into(),
            TrialKind::Robot => continue,
        };
        let o = counts_as_success(r);
        let e = rows.entry((r.planner.clone(), family)).or_default();
        e.0 += u64::from(p && !o);
        e.1 += u64::from(!p && o);
        e.2 += 1;
    }
    rows.into_iter()
        .map(|((planner, family), (a, b, n))| PlannerPair {
            planner,
            family,
            n,
            only_paper: a,
            only_other: b,
            p_worse: mcnemar_p(a, b),
            p_better: mcnemar_p(b, a),
        })
        .collect()
}

/// One row of [`planner_pairs`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlannerPair {
    /// The planner compared with `paper`.
    pub planner: String,
    /// The rate family (`table2_overall.<modality>` or `table3_overall`).
    pub family: String,
    /// Paired trials.
    pub n: u64,
    /// Trials only `paper` got right.
    pub only_paper: u64,
    /// Trials only this planner got right.
    pub only_other: u64,
    /// One-sided McNemar p that this planner is worse than `paper`.
    pub p_worse: f64,
    /// One-sided McNemar p that this planner is better than `paper`.
    pub p_better: f64,
}

/// [`planner_pairs`] as a markdown section (empty when only `paper` ran).
pub fn render_planner_pairs_markdown(records: &[TrialRecord]) -> String {
    use std::fmt::Write;
    let rows = planner_pairs(records);
    if rows.is_empty() {
        return String::new();
    }
    let mut md = String::from(
        "### Planners against `paper` on the same trials (paired, exact McNemar)\n\n\
         | planner | rate | paired trials | only paper | only planner | p (worse) | p (better) |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {:.4} | {:.4} |",
            r.planner, r.family, r.n, r.only_paper, r.only_other, r.p_worse, r.p_better
        );
    }
    md.push('\n');
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(k: u64, n: u64) -> Count {
        Count { k, n }
    }

    #[test]
    fn binomial_tail_matches_hand_values() {
        assert_eq!(binomial_half_tail(0, 5), 1.0);
        assert!((binomial_half_tail(5, 5) - 1.0 / 32.0).abs() < 1e-12);
        assert!((binomial_half_tail(4, 5) - 6.0 / 32.0).abs() < 1e-12);
        assert!((binomial_half_tail(1, 1) - 0.5).abs() < 1e-12);
        assert_eq!(binomial_half_tail(3, 2), 0.0);
        assert!((mcnemar_p(6, 0) - 1.0 / 64.0).abs() < 1e-12);
        // 7 lost, 1 gained: (C(8,7) + C(8,8)) / 256 = 9/256.
        assert!((mcnemar_p(7, 1) - 9.0 / 256.0).abs() < 1e-12);
    }

    #[test]
    fn large_counts_use_stirling_and_bisection_with_the_same_answers() {
        // Stirling's ln n! against the sum of logarithms.
        for n in [16u64, 100, 20_000] {
            let exact: f64 = (2..=n).map(|i| (i as f64).ln()).sum();
            assert!((ln_factorial(n) - exact).abs() < 1e-9 * exact, "{n}");
        }
        // The bisection finds the drop the linear search finds, and the tail stops early
        // without changing the p-value beyond rounding.
        // (The smallest flagged drop: flagged at d, not at d - 1; a linear search from 1 finds the
        // same d and takes minutes here.)
        let base = count(12_000, 20_000);
        let d = unpaired_detectable(base).expect("a detectable drop");
        assert!(fisher_lower_p(count(base.k - d, base.n), base) < ALPHA);
        assert!(fisher_lower_p(count(base.k - d + 1, base.n), base) >= ALPHA);
        let started = std::time::Instant::now();
        let huge = count(MAX_COUNT / 2, MAX_COUNT);
        assert!(unpaired_detectable(huge).is_some());
        assert!(fisher_lower_p(count(huge.k - 5000, huge.n), huge) < ALPHA);
        assert!(started.elapsed().as_secs_f64() < 20.0, "{:?}", started.elapsed());
    }

    #[test]
    fn a_count_beyond_any_campaign_and_an_unknown_key_are_refused() {
        let mut s = Summary::from_records(&[], &RunMeta::default());
        s.counts.insert("table3.overall".into(), count(1, MAX_COUNT + 1));
        let e = validate(&s, Path::new("summary.json")).unwrap_err().to_string();
        assert!(e.contains("counts.table3.overall") && e.contains("n ≤"), "{e}");
        let mut s = Summary::from_records(&[], &RunMeta::default());
        for (key, _) in documented_rates(&s) {
            s.counts.insert(key, count(0, 0));
        }
        assert!(validate(&s, Path::new("summary.json")).is_ok());
        s.counts.insert("table9.bogus".into(), count(1, 2));
        let e = validate(&s, Path::new("summary.json")).unwrap_err().to_string();
        assert!(
            e.contains("counts.table9.bogus") && e.contains("documented"),
            "{e}"
        );
    }

    #[test]
    fn fisher_matches_hand_values() {
        // 0/4 against 4/4: one table of C(8,4) = 70 is this extreme.
        assert!((fisher_lower_p(count(0, 4), count(4, 4)) - 1.0 / 70.0).abs() < 1e-12);
        // 1/4 against 4/4: (C(5,1)C(3,3) + C(5,0)C(3,4)=0 ...) tables x ≤ 1 of 5 successes in 4 draws:
        // x = 1: C(5,1)C(3,3) = 5 → 5/70 (x = 0 impossible, 5 successes > 4 baseline draws).
        assert!((fisher_lower_p(count(1, 4), count(4, 4)) - 5.0 / 70.0).abs() < 1e-12);
        // Equal rates are never significant; higher is p near 1.
        assert!(fisher_lower_p(count(17, 40), count(17, 40)) > 0.5);
        assert_eq!(fisher_lower_p(count(0, 0), count(3, 4)), 1.0);
    }

    #[test]
    fn fisher_by_term_ratios_matches_the_sum_of_binomial_coefficients() {
        // The defining sum, one binomial coefficient per term.
        let direct = |c: Count, b: Count| {
            let (total, successes) = (c.n + b.n, c.k + b.k);
            let lo = successes.saturating_sub(b.n);
            (lo..=c.k.min(successes))
                .map(|x| {
                    (ln_choose(successes, x) + ln_choose(total - successes, c.n - x) - ln_choose(total, c.n))
                        .exp()
                })
                .sum::<f64>()
                .min(1.0)
        };
        for (ck, cn, bk, bn) in [
            (3, 40, 17, 40),
            (0, 4, 4, 4),
            (40, 40, 0, 40),
            (120, 400, 160, 400),
            (5, 7, 30, 31),
            (0, 9, 0, 9),
        ] {
            let (c, b) = (count(ck, cn), count(bk, bn));
            let (fast, slow) = (fisher_lower_p(c, b), direct(c, b));
            assert!(
                (fast - slow).abs() < 1e-9 * slow.max(1e-300),
                "{c:?} {b:?}: {fast} {slow}"
            );
        }
        // A rate of a 100 000-trial campaign (minutes with a coefficient per term).
        let d = unpaired_detectable(count(6_000, 12_500)).unwrap();
        assert!(fisher_lower_p(count(6_000 - d, 12_500), count(6_000, 12_500)) < ALPHA);
        assert!(fisher_lower_p(count(6_000 - d + 1, 12_500), count(6_000, 12_500)) >= ALPHA);
    }

    #[test]
    fn detectable_drops_follow_the_tests() {
        assert_eq!(paired_detectable(3, 4), Some(1));
        assert_eq!(paired_detectable(0, 4), None);
        assert_eq!(paired_detectable(17, 40), Some(6));
        assert_eq!(paired_detectable(5, 40), None);
        // 4/4 needs 0/4 (p = 1/70); 3/4 can never be flagged (0/4 gives p = C(4,0)C(4,3)... ≥ α).
        assert_eq!(unpaired_detectable(count(4, 4)), Some(4));
        let d = unpaired_detectable(count(17, 40)).unwrap();
        let flagged = fisher_lower_p(count(17 - d, 40), count(17, 40));
        let not = fisher_lower_p(count(17 - d + 1, 40), count(17, 40));
        assert!(flagged < ALPHA && not >= ALPHA, "{d} {flagged} {not}");
    }

    proptest::proptest! {
        #[test]
        fn fisher_is_monotone_in_the_current_count(n in 1u64..60, k0 in 0u64..60, k in 0u64..59) {
            let (k0, k) = (k0.min(n), k.min(n - 1));
            let b = count(k0, n);
            let lower = fisher_lower_p(count(k, n), b);
            let higher = fisher_lower_p(count(k + 1, n), b);
            proptest::prop_assert!(lower <= higher + 1e-12 && (0.0..=1.0 + 1e-12).contains(&lower));
        }

        #[test]
        fn mcnemar_falls_with_more_lost(lost in 0u64..40, gained in 0u64..40) {
            proptest::prop_assert!(mcnemar_p(lost + 1, gained) <= mcnemar_p(lost, gained) + 1e-12);
        }
    }
}

//! The two-sided Fisher exact test of a campaign's overall rates against the paper's 40 trials per
//! column (Table 2's three columns, Table 3), and its section of report.md.

use crate::report::paper;
use crate::report::summary::{Count, Summary};
use std::fmt::Write as _;

/// The paper's trials per column of Table 2 and of Table 3: ten objects, four trials each.
pub(crate) const PAPER_TRIALS_PER_COLUMN: u64 = 10 * paper::TRIALS_PER_OBJECT as u64;

/// ln C(n, k) (0 for k > n).
fn ln_choose(n: u64, k: u64) -> f64 {
    if k > n {
        return f64::NEG_INFINITY;
    }
    let k = k.min(n - k);
    (0..k)
        .map(|i| ((n - i) as f64).ln() - ((i + 1) as f64).ln())
        .sum()
}

/// Two-sided Fisher exact p-value of the 2 × 2 table of `a` (successes k of n) against `b`: with
/// both margins fixed, the total probability under the hypergeometric law of every table no more
/// likely than the observed one (relative tolerance 1e-7, as R's `fisher.test`). 1 when either n
/// is 0.
pub(crate) fn fisher_two_sided_p(a: Count, b: Count) -> f64 {
    if a.n == 0 || b.n == 0 {
        return 1.0;
    }
    let total = a.n + b.n;
    let successes = a.k + b.k;
    let ln_denom = ln_choose(total, a.n);
    let p = |x: u64| (ln_choose(successes, x) + ln_choose(total - successes, a.n - x) - ln_denom).exp();
    let observed = p(a.k);
    let lo = successes.saturating_sub(b.n);
    let hi = a.n.min(successes);
    (lo..=hi)
        .map(p)
        .filter(|q| *q <= observed * (1.0 + 1e-7))
        .sum::<f64>()
        .min(1.0)
}

/// The paper's count for a rate of its 40 trials.
fn paper_count(rate: f64) -> Count {
    Count {
        k: (rate * PAPER_TRIALS_PER_COLUMN as f64).round() as u64,
        n: PAPER_TRIALS_PER_COLUMN,
    }
}

/// The section "Against the paper: Fisher's exact test" of report.md: for a campaign of the
/// paper's objects only, each overall column of Table 2 and Table 3 (planner `paper`) against the
/// paper's 40 trials, with the two-sided p-value. Nothing for other campaigns.
pub(crate) fn render_markdown(s: &Summary) -> String {
    let mut md = String::new();
    let objects: Vec<&String> = s
        .table2
        .per_object
        .keys()
        .chain(s.table3.per_object.keys())
        .collect();
    if objects.is_empty() || objects.iter().any(|o| paper::table2_row(o).is_none()) {
        return md;
    }
    let (l, st, b) = paper::TABLE2_OVERALL;
    let rows = [
        ("Table 2 laser", "table2.overall.laser", l),
        ("Table 2 stereo", "table2.overall.stereo", st),
        ("Table 2 both", "table2.overall.both", b),
        ("Table 3", "table3.overall", paper::TABLE3_OVERALL),
    ];
    let _ = writeln!(md, "## Against the paper: Fisher's exact test\n");
    let _ = writeln!(
        md,
        "Each overall column (planner `paper`) against the paper's {PAPER_TRIALS_PER_COLUMN} trials per column \
         (ten objects, four trials each): the two-sided Fisher exact p-value of the 2 × 2 table (successes \
         and failures, simulation and paper). p < 0.05 rejects \"the same rate as the paper\".\n"
    );
    let _ = writeln!(md, "| Column | Simulation | Paper | p (two-sided) |");
    let _ = writeln!(md, "|---|---:|---:|---:|");
    for (label, key, rate) in rows {
        let Some(sim) = s.counts.get(key).copied().filter(|c| c.n > 0) else {
            continue;
        };
        let p = paper_count(rate);
        let value = fisher_two_sided_p(sim, p);
        let shown = if value >= 0.001 {
            format!("{value:.3}")
        } else {
            format!("{value:.1e}")
        };
        let _ = writeln!(
            md,
            "| {label} | {}/{} ({:.1} %) | {}/{} ({:.1} %) | {shown} |",
            sim.k,
            sim.n,
            100.0 * sim.k as f64 / sim.n as f64,
            p.k,
            p.n,
            100.0 * rate,
        );
    }
    let _ = writeln!(md);
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(k: u64, n: u64) -> Count {
        Count { k, n }
    }

    #[test]
    fn two_sided_fisher_matches_r() {
        // R: fisher.test(matrix(c(3, 1, 1, 3), 2))$p.value = 0.4857143 (the tea-tasting table).
        assert!((fisher_two_sided_p(c(3, 4), c(1, 4)) - 0.485_714_3).abs() < 1e-6);
        // 65 % vs 90 % of 40: 0.0144757 (exact rational arithmetic, Python's math.comb).
        let p = fisher_two_sided_p(c(26, 40), c(36, 40));
        assert!((p - 0.014_475_7).abs() < 1e-6, "{p}");
        // Issue 23's numbers: 173/250 vs 36/40 p = 0.007, 152/250 vs 25/40 p = 0.86.
        assert!((fisher_two_sided_p(c(173, 250), c(36, 40)) - 0.007_034_8).abs() < 1e-6);
        assert!((fisher_two_sided_p(c(152, 250), c(25, 40)) - 0.863_577).abs() < 1e-5);
        // Symmetric in the two rows, 1 for equal rates.
        assert!((fisher_two_sided_p(c(36, 40), c(26, 40)) - p).abs() < 1e-12);
        assert!((fisher_two_sided_p(c(25, 40), c(25, 40)) - 1.0).abs() < 1e-9);
        assert_eq!(fisher_two_sided_p(c(0, 0), c(3, 4)), 1.0);
    }
}

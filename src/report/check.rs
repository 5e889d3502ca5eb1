//! `graspsim check`: has a rate fallen below the baseline beyond its statistical tolerance?
//!
//! Every rate of the baseline's `counts` (Tables 2 and 3 per object and overall, and the planner
//! comparison) is compared with the same key of the current summary.
//!
//! # The test
//! A one-sided score test at level α = 0.025 of H₀: "the current success probability is at least
//! the baseline rate p₀", with p₀ = k₀/n₀ taken as known. With the current count k out of n, the
//! rate *regresses* when the upper end of the current rate's Wilson 95 % score interval (two-sided
//! 95 %, z = 1.95996) lies strictly below p₀. That is the same as the score statistic
//! (p̂ − p₀)/√(p₀(1 − p₀)/n) falling below −z, so a true rate equal to the baseline is flagged
//! with probability at most 2.5 % per key (not corrected for the number of keys).
//! The reported `tolerance` is that upper bound minus p̂: how far below the baseline the current
//! estimate may lie before it regresses.
//!
//! Skipped: keys whose baseline or current count has n = 0. A key of the baseline that is missing
//! from the current summary is a regression.

use crate::report::summary::{Count, Summary, wilson};
use serde::{Deserialize, Serialize};

/// One rate that fell below the baseline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Regression {
    /// The rate's dotted key (`table3.per_object.Dextro`).
    pub key: String,
    /// The baseline rate, 0..1.
    pub baseline: f64,
    /// The current rate, 0..1 (`None` when the key is missing from the current summary).
    pub current: Option<f64>,
    /// Trials behind the current rate (0 when missing).
    pub n: u64,
    /// Wilson 95 % upper bound of the current rate minus the current rate (0 when missing).
    pub tolerance: f64,
}

/// The result of a check.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct CheckResult {
    /// The rates that regressed, in key order.
    pub regressions: Vec<Regression>,
    /// How many keys were compared.
    pub compared: usize,
    /// Keys skipped because a count had n = 0.
    pub skipped: Vec<String>,
}

impl CheckResult {
    /// True when nothing regressed.
    pub fn passed(&self) -> bool {
        self.regressions.is_empty()
    }
}

/// Whether `current` regresses against the baseline rate `baseline` (see the module docs):
/// `Some((rate, tolerance))` of the current count when it does, `None` when it does not or when
/// `current.n` is 0.
pub fn regresses(current: Count, baseline: f64) -> Option<(f64, f64)> {
    let rate = current.rate()?;
    let (_, upper) = wilson(current.k, current.n)?;
    (upper < baseline).then_some((rate, upper - rate))
}

/// Compares every rate of `baseline` with `current`.
pub fn check(current: &Summary, baseline: &Summary) -> CheckResult {
    let mut result = CheckResult::default();
    for (key, base) in &baseline.counts {
        let Some(base_rate) = base.rate() else {
            result.skipped.push(key.clone());
            continue;
        };
        let Some(cur) = current.counts.get(key) else {
            result.regressions.push(Regression {
                key: key.clone(),
                baseline: base_rate,
                current: None,
                n: 0,
                tolerance: 0.0,
            });
            result.compared += 1;
            continue;
        };
        if cur.n == 0 {
            result.skipped.push(key.clone());
            continue;
        }
        result.compared += 1;
        if let Some((rate, tolerance)) = regresses(*cur, base_rate) {
            result.regressions.push(Regression {
                key: key.clone(),
                baseline: base_rate,
                current: Some(rate),
                n: cur.n,
                tolerance,
            });
        }
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regression_needs_the_upper_bound_below_the_baseline() {
        // 2/10: Wilson upper bound ≈ 0.510.
        assert!(regresses(Count { k: 2, n: 10 }, 0.9).is_some());
        assert!(regresses(Count { k: 2, n: 10 }, 0.5).is_none());
        // The same 20 % with 100 trials: upper ≈ 0.289, so 0.5 now regresses.
        let (rate, tol) = regresses(Count { k: 20, n: 100 }, 0.5).unwrap();
        assert!((rate - 0.2).abs() < 1e-12 && (tol - 0.0888).abs() < 1e-3, "{tol}");
        // Never below a baseline of 0, never with an equal rate.
        assert!(regresses(Count { k: 0, n: 100 }, 0.0).is_none());
        assert!(regresses(Count { k: 90, n: 100 }, 0.9).is_none());
        assert!(regresses(Count { k: 0, n: 0 }, 1.0).is_none());
    }
}

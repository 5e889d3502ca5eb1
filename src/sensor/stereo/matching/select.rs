//! Choosing each pixel's disparity from the aggregated sums: winner-take-all with the uniqueness
//! test and sub-pixel refinement for the left image, and the left-right consistency check through
//! the right image's minima taken from the same sums.

use super::Subpixel;

/// The index of the first element equal to `v` (0 when there is none). Scans chunks of 16 with a
/// branch-free test (vectorises) before looking inside the hit chunk.
fn first_index_of(s: &[i16], v: i16) -> usize {
    let chunk = s
        .chunks(16)
        .position(|c| c.iter().fold(false, |hit, &x| hit | (x == v)))
        .unwrap_or(0);
    let start = chunk * 16;
    start + s[start..].iter().position(|&x| x == v).unwrap_or(0)
}

/// Left-image winner-take-all of one pixel's aggregated costs: `(disparity index with sub-pixel
/// offset, accepted by the uniqueness test)`.
pub(super) fn select_left(s: &[i16], subpixel: Subpixel, uniqueness_ratio: f32) -> (f32, bool) {
    let best_val = s.iter().copied().fold(i16::MAX, i16::min);
    let best = first_index_of(s, best_val);
    let mut unique = true;
    if uniqueness_ratio > 0.0 {
        let far_left = s[..best.saturating_sub(1)]
            .iter()
            .copied()
            .fold(i16::MAX, i16::min);
        let far_right = s
            .get(best + 2..)
            .unwrap_or(&[])
            .iter()
            .copied()
            .fold(i16::MAX, i16::min);
        let second = far_left.min(far_right);
        unique = second == i16::MAX || best_val as f32 <= (1.0 - uniqueness_ratio) * second as f32;
    }
    let mut d = best as f32;
    if best > 0 && best + 1 < s.len() {
        let (a, b, c) = (s[best - 1] as f32, best_val as f32, s[best + 1] as f32);
        let den = match subpixel {
            Subpixel::None => 0.0,
            Subpixel::Parabola => a - 2.0 * b + c,
            Subpixel::Equiangular => a.max(c) - b,
        };
        if den > 0.0 {
            d += (a - c) / (2.0 * den);
        }
    }
    (d, unique)
}

/// Right-image minima from the left-indexed sums of one row: `out[xr]` = the smallest
/// `S(xr + min_d + k, k)` over `k` and valid left pixels, or `i16::MAX` when there is none.
/// `ring` is an `nd`-long scratch buffer indexed by `(-xr) mod nd`: left pixel `x` updates the
/// slots of right pixels `x - min_d - k` (two contiguous pieces, vectorised), and right pixel
/// `x - min_d - (nd - 1)` is complete after pixel `x`.
pub(super) fn right_minima_row(
    sums: &[i16],
    left_valid: &[bool],
    nd: usize,
    min_d: i32,
    ring: &mut [i16],
    out: &mut [i16],
) {
    let width = left_valid.len();
    ring.fill(i16::MAX);
    out.fill(i16::MAX);
    let min_d = min_d as i64;
    let last = nd as i64 - 1;
    for x in 0..width + nd - 1 {
        let s0 = (min_d - x as i64).rem_euclid(nd as i64) as usize;
        if x < width && left_valid[x] {
            let s = &sums[x * nd..(x + 1) * nd];
            let split = nd - s0;
            for (part, slot0) in [(&s[..split], s0), (&s[split..], 0)] {
                for (r, &v) in ring[slot0..slot0 + part.len()].iter_mut().zip(part) {
                    *r = (*r).min(v);
                }
            }
        }
        let xr = x as i64 - min_d - last;
        let slot = (s0 + nd - 1) % nd;
        if (0..width as i64).contains(&xr) {
            out[xr as usize] = ring[slot];
        }
        ring[slot] = i16::MAX;
    }
}

/// Left-right consistency of left pixel `x` whose disparity index (with sub-pixel offset) is
/// `k_left` and whose match is right pixel `xr`: true when some right disparity index within
/// `max_diff` of `k_left` attains the right pixel's minimum `right_min` (see
/// [`right_minima_row`]), i.e. when the right image's winner-take-all could pick a disparity
/// within `max_diff` of the left one.
#[allow(clippy::too_many_arguments)]
pub(super) fn lr_consistent(
    sums: &[i16],
    left_valid: &[bool],
    nd: usize,
    min_d: i32,
    xr: usize,
    k_left: f32,
    max_diff: f32,
    right_min: i16,
) -> bool {
    if right_min == i16::MAX {
        return false;
    }
    let lo = (k_left - max_diff).ceil().max(0.0) as usize;
    let hi = ((k_left + max_diff).floor() as i64).min(nd as i64 - 1);
    (lo as i64..=hi).any(|k| {
        let x = xr as i64 + min_d as i64 + k;
        x >= 0
            && (x as usize) < left_valid.len()
            && left_valid[x as usize]
            && sums[x as usize * nd + k as usize] == right_min
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn ring_right_minima_and_lr_check_equal_brute_force(
            w in 1usize..40, nd in 1usize..12, min_d in -15i32..15, seed in 0u64..1000,
            k_left in 0f32..12.0, max_diff in 0f32..2.0,
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let sums: Vec<i16> = (0..w * nd).map(|_| rng.random_range(0..20)).collect();
            let valid: Vec<bool> = (0..w).map(|_| rng.random_bool(0.8)).collect();
            let (mut ring, mut out) = (vec![0; nd], vec![0; w]);
            right_minima_row(&sums, &valid, nd, min_d, &mut ring, &mut out);
            for (xr, &right_min) in out.iter().enumerate() {
                // Candidates of right pixel xr: (k, S) over valid left pixels xr + min_d + k.
                let cands: Vec<(usize, i16)> = (0..nd)
                    .filter_map(|k| {
                        let x = xr as i64 + min_d as i64 + k as i64;
                        (x >= 0 && x < w as i64 && valid[x as usize]).then(|| (k, sums[x as usize * nd + k]))
                    })
                    .collect();
                let best = cands.iter().map(|c| c.1).min();
                prop_assert_eq!(right_min, best.unwrap_or(i16::MAX), "xr = {}", xr);
                let expected = best.is_some_and(|b| {
                    cands.iter().any(|&(k, v)| v == b && (k as f32 - k_left).abs() <= max_diff)
                });
                let got = lr_consistent(&sums, &valid, nd, min_d, xr, k_left, max_diff, right_min);
                prop_assert_eq!(got, expected, "xr = {}", xr);
            }
        }
    }

    #[test]
    fn wta_parabola_recovers_an_exact_vertex() {
        // Costs on the parabola 3 (k - 4.3)^2 + 5 (scaled, rounded) peak between 4 and 5.
        let s: Vec<i16> = (0..10)
            .map(|k| (30.0 * (k as f32 - 4.3).powi(2) + 50.0).round() as i16)
            .collect();
        let (d, unique) = select_left(&s, Subpixel::Parabola, 0.1);
        assert!((d - 4.3).abs() < 0.02, "{d}");
        assert!(unique);
        assert_eq!(select_left(&s, Subpixel::None, 0.0).0, 4.0);
        // A V with slopes 10 and its vertex at 4.3: the equiangular fit is exact.
        let v: Vec<i16> = (0..10)
            .map(|k| (10.0 * (k as f32 - 4.3).abs() * 10.0).round() as i16)
            .collect();
        assert!((select_left(&v, Subpixel::Equiangular, 0.0).0 - 4.3).abs() < 0.01);
        // Two equally good minima far apart fail the uniqueness test.
        let s = [9, 3, 9, 9, 9, 3, 9];
        assert!(!select_left(&s, Subpixel::Parabola, 0.05).1);
        assert!(select_left(&s, Subpixel::Parabola, 0.0).1);
    }
}

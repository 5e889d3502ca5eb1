//! Mixed pixels: at a depth edge the beam straddles a near and a far surface and the scanner
//! reports a range in between.

use rand::Rng;

use super::scanner::{LaserError, MixedPixelSettings};

/// Replaces, at depth edges, returned ranges by mixed ranges, in place; returns the cells that
/// were mixed, in increasing order.
///
/// `ranges` is a row-major `width × height` grid of true ranges in metres; a non-finite entry
/// (NaN) is a ray that did not return. A cell is at a depth edge when one of its four neighbours
/// returned with a range that differs by more than `settings.jump_m`; such a cell becomes, with
/// probability `settings.probability`, a range `r + u·(r_n − r)` with `u` uniform in 0..1 and
/// `r_n` the neighbour's range of largest jump: the beam footprint straddled both surfaces.
/// Neighbours that did not return (the blue table) add nothing to the echo, so they make no
/// mixed pixels. Decisions use the unmixed ranges, so the result does not depend on the visiting
/// order. Does nothing when mixing is disabled.
///
/// # Errors
/// [`LaserError::GridMismatch`] when `ranges.len() != width·height`.
pub(crate) fn mix_edges<R: Rng + ?Sized>(
    ranges: &mut [f64],
    width: usize,
    height: usize,
    settings: &MixedPixelSettings,
    rng: &mut R,
) -> Result<Vec<usize>, LaserError> {
    if width.checked_mul(height) != Some(ranges.len()) {
        return Err(LaserError::GridMismatch {
            cells: ranges.len(),
            width,
            height,
        });
    }
    if !settings.enabled || settings.probability <= 0.0 {
        return Ok(Vec::new());
    }
    // Changes are collected first and applied after the pass, so every decision sees true ranges.
    let mut changes: Vec<(usize, f64)> = Vec::new();
    for row in 0..height {
        for col in 0..width {
            let i = row * width + col;
            let r = ranges[i];
            if !r.is_finite() {
                continue;
            }
            let mut best = f64::NAN;
            let mut largest = settings.jump_m;
            let mut consider = |j: usize| {
                let jump = (ranges[j] - r).abs();
                // NaN (no return) compares false and is skipped.
                if jump > largest {
                    largest = jump;
                    best = ranges[j];
                }
            };
            if col > 0 {
                consider(i - 1);
            }
            if col + 1 < width {
                consider(i + 1);
            }
            if row > 0 {
                consider(i - width);
            }
            if row + 1 < height {
                consider(i + width);
            }
            if best.is_finite() && rng.random::<f64>() < settings.probability {
                let u: f64 = rng.random();
                changes.push((i, r + u * (best - r)));
            }
        }
    }
    let mut mixed = Vec::with_capacity(changes.len());
    for (i, r) in changes {
        ranges[i] = r;
        mixed.push(i);
    }
    Ok(mixed)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;

    proptest! {
        #[test]
        fn mixed_ranges_lie_between_the_two_surfaces(seed in 0u64..1000, p in 0.0f64..=1.0) {
            let (w, h, original) = square_on_background();
            let mut grid = original.clone();
            let settings = MixedPixelSettings { enabled: true, jump_m: 0.1, probability: p };
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mixed = mix_edges(&mut grid, w, h, &settings, &mut rng).unwrap();
            prop_assert!(mixed.windows(2).all(|m| m[0] < m[1]));
            for i in 0..w * h {
                if mixed.contains(&i) {
                    prop_assert!((1.0..=2.0).contains(&grid[i]));
                } else {
                    prop_assert!(grid[i] == original[i] || (grid[i].is_nan() && original[i].is_nan()));
                }
                if original[i].is_nan() {
                    prop_assert!(!mixed.contains(&i) && grid[i].is_nan());
                }
            }
            // Only cells next to the square's border can be mixed.
            let near_edge = |i: usize| {
                let (r, c) = ((i / w) as i64, (i % w) as i64);
                (2..=6).contains(&r) && (3..=8).contains(&c)
            };
            prop_assert!(mixed.iter().all(|&i| near_edge(i)));
        }
    }

    /// A near 3 x 4 square (range 1 m) on a far background (2 m), with a column of no returns.
    fn square_on_background() -> (usize, usize, Vec<f64>) {
        let (w, h) = (12, 9);
        let grid = (0..w * h)
            .map(|i| {
                let (r, c) = (i / w, i % w);
                if (3..6).contains(&r) && (4..8).contains(&c) {
                    1.0
                } else if c == 0 {
                    f64::NAN
                } else {
                    2.0
                }
            })
            .collect();
        (w, h, grid)
    }

    #[test]
    fn every_edge_cell_mixes_at_probability_one() {
        let (w, h, mut grid) = square_on_background();
        let settings = MixedPixelSettings {
            enabled: true,
            jump_m: 0.1,
            probability: 1.0,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mixed = mix_edges(&mut grid, w, h, &settings, &mut rng).unwrap();
        // The square's 10 border cells and the 14 background cells touching it.
        assert_eq!(mixed.len(), 10 + 14);
    }

    #[test]
    fn mixing_is_off_when_disabled_and_checks_the_grid() {
        let mut grid = vec![1.0, 2.0, 1.0, 2.0];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let off = MixedPixelSettings {
            enabled: false,
            ..Default::default()
        };
        assert!(mix_edges(&mut grid, 2, 2, &off, &mut rng).unwrap().is_empty());
        assert_eq!(grid, vec![1.0, 2.0, 1.0, 2.0]);
        assert!(matches!(
            mix_edges(&mut grid, 3, 2, &MixedPixelSettings::default(), &mut rng),
            Err(LaserError::GridMismatch {
                cells: 4,
                width: 3,
                height: 2
            })
        ));
    }
}

//! Seeded noise shared by the simulated sensors.
//!
//! Every random draw in the sensors goes through a [`ChaCha8Rng`] made by `seeded_rng` from the
//! caller's seed and a fixed *stream* number per purpose (range noise, mixed pixels, outliers,
//! image noise, ...). Separate streams keep purposes independent: switching mixed pixels off
//! does not change the range noise of the other rays, so two scans that differ only in that
//! switch can be compared ray by ray.

use crate::math::normal_cdf;
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Stream of the laser's Gaussian range noise.
pub(crate) const STREAM_LASER_RANGE: u64 = 1;
/// Stream of the laser's mixed-pixel ("veil") decisions.
pub(crate) const STREAM_LASER_MIXED: u64 = 2;
/// Stream of the laser's spurious returns (outliers).
pub(crate) const STREAM_LASER_OUTLIER: u64 = 3;
/// Stream of the camera's pixel noise.
pub(crate) const STREAM_IMAGE: u64 = 4;

/// A ChaCha8 generator for `seed` on the given `stream` (one of the `STREAM_*` constants).
/// The same `(seed, stream)` always gives the same sequence, on every platform.
pub(crate) fn seeded_rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A new seed derived from `seed` and a `tag` (for example the camera index), so that the two
/// images of a stereo pair get independent noise from one trial seed. SplitMix64 finaliser:
/// different `(seed, tag)` pairs give well-mixed, distinct results.
pub(crate) fn derive_seed(seed: u64, tag: u64) -> u64 {
    let mut z = seed ^ tag.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Standard deviation of a range measurement, metres: `sigma0_m + per_m * range_m`
/// (a constant part plus a part growing with distance, as for triangulation and
/// time-of-flight scanners). Negative inputs are treated as 0.
pub(crate) fn range_sigma(sigma0_m: f64, per_m: f64, range_m: f64) -> f64 {
    sigma0_m.max(0.0) + per_m.max(0.0) * range_m.max(0.0)
}

/// One draw of a zero-mean Gaussian with standard deviation `sigma` (0 gives exactly 0).
pub(crate) fn gaussian<R: Rng + ?Sized>(rng: &mut R, sigma: f64) -> f64 {
    if sigma > 0.0 {
        let z: f64 = rng.sample(StandardNormal);
        sigma * z
    } else {
        0.0
    }
}

/// Adds independent Gaussian noise of `sigma_grey` grey levels to every byte of an 8-bit image
/// (RGB, grey, any layout), rounding to the nearest level and clamping to 0..=255, in place.
/// Models the camera's read-out and shot noise. A `sigma_grey` of 0 or less (or NaN) leaves the
/// image unchanged. Deterministic for a given `seed`.
///
/// For an integer grey level `v`, `round(v + σz) = v + round(σz)`, so the noise is drawn directly
/// as the integer `round(σz)` from a `RoundedGaussian` table: the same distribution as rounding
/// continuous Gaussian noise, about five times faster than sampling a Gaussian per byte.
pub fn add_image_noise(image: &mut [u8], sigma_grey: f64, seed: u64) {
    if sigma_grey.is_nan() || sigma_grey <= 0.0 {
        return;
    }
    let sampler = RoundedGaussian::new(sigma_grey);
    let mut rng = seeded_rng(seed, STREAM_IMAGE);
    // Random bits in blocks: ChaCha fills a buffer much faster than it yields single words.
    let mut bits = [0u8; 8192];
    for block in image.chunks_mut(bits.len() / 2) {
        let used = &mut bits[..2 * block.len()];
        rng.fill_bytes(used);
        for (v, u) in block.iter_mut().zip(used.chunks_exact(2)) {
            *v = sampler.add(*v, u16::from_le_bytes([u[0], u[1]]));
        }
    }
}

/// Sampler of `round(σ·z)` for a standard normal `z`, by inverse-CDF lookup of a 16-bit uniform
/// number: entry `u` of the table is the smallest integer `k` with
/// `Φ((k + ½)/σ) ≥ (u + ½)/65536`. Each offset's probability is thus exact to 1/65536, and
/// offsets rarer than that (beyond about 4.2σ) are not drawn. Offsets are limited to ±256,
/// which is all an 8-bit image can show.
#[derive(Debug, Clone)]
pub(crate) struct RoundedGaussian {
    table: Vec<i16>,
}

impl RoundedGaussian {
    /// The table for standard deviation `sigma` (> 0; smaller values give the zero offset).
    pub(crate) fn new(sigma: f64) -> Self {
        const LIMIT: i32 = 256;
        // cdf[j] = P(offset ≤ j − LIMIT).
        let cdf: Vec<f64> = (-LIMIT..=LIMIT)
            .map(|k| normal_cdf((f64::from(k) + 0.5) / sigma))
            .collect();
        let mut table = Vec::with_capacity(1 << 16);
        let mut j = 0;
        for u in 0..(1u32 << 16) {
            let target = (f64::from(u) + 0.5) / 65536.0;
            while j + 1 < cdf.len() && cdf[j] < target {
                j += 1;
            }
            table.push((j as i32 - LIMIT) as i16);
        }
        RoundedGaussian { table }
    }

    /// The offset for the uniform 16-bit number `u`.
    pub(crate) fn offset(&self, u: u16) -> i32 {
        i32::from(self.table[usize::from(u)])
    }

    /// `v` plus the offset for `u`, clamped to 0..=255.
    pub(crate) fn add(&self, v: u8, u: u16) -> u8 {
        (i32::from(v) + self.offset(u)).clamp(0, 255) as u8
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream_same_numbers() {
        let draw = |seed: u64, stream: u64| {
            let mut rng = seeded_rng(seed, stream);
            (0..4).map(|_| rng.random::<u64>()).collect::<Vec<_>>()
        };
        let (a, b, c) = (draw(7, 1), draw(7, 1), draw(7, 2));
        assert_eq!(a, b);
        assert_ne!(a, c, "another stream gives other numbers");
    }

    #[test]
    fn derived_seeds_differ() {
        let s: Vec<u64> = (0..100).map(|t| derive_seed(42, t)).collect();
        let mut sorted = s.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted.len(), s.len());
        assert_ne!(derive_seed(1, 0), derive_seed(2, 0));
    }

    #[test]
    fn range_sigma_grows_with_range() {
        assert_eq!(range_sigma(0.001, 0.002, 0.0), 0.001);
        assert!((range_sigma(0.001, 0.002, 2.0) - 0.005).abs() < 1e-15);
        assert_eq!(range_sigma(-1.0, -1.0, 3.0), 0.0);
    }

    #[test]
    fn zero_sigma_leaves_image_alone() {
        let mut img = vec![0u8, 17, 128, 255];
        add_image_noise(&mut img, 0.0, 3);
        add_image_noise(&mut img, f64::NAN, 3);
        assert_eq!(img, vec![0, 17, 128, 255]);
    }

    #[test]
    fn image_noise_has_the_asked_spread_and_is_seeded() {
        let mut a = vec![128u8; 200_000];
        let mut b = a.clone();
        add_image_noise(&mut a, 4.0, 11);
        add_image_noise(&mut b, 4.0, 11);
        assert_eq!(a, b);
        let n = a.len() as f64;
        let mean = a.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
        let var = a.iter().map(|&v| (f64::from(v) - mean).powi(2)).sum::<f64>() / n;
        assert!((mean - 128.0).abs() < 0.05, "mean {mean}");
        // Rounding adds 1/12 grey level² of variance.
        assert!((var - (16.0 + 1.0 / 12.0)).abs() < 0.3, "variance {var}");
        let mut c = vec![128u8; 1000];
        add_image_noise(&mut c, 4.0, 12);
        assert_ne!(&a[..1000], &c[..]);
        // Lengths that are not a multiple of 4 get noise to the last byte.
        let mut odd = vec![128u8; 7];
        add_image_noise(&mut odd, 30.0, 1);
        assert!(odd[4..].iter().any(|&v| v != 128));
    }

    #[test]
    fn rounded_gaussian_table_has_the_right_moments() {
        for sigma in [0.3, 1.0, 2.5, 8.0] {
            let g = RoundedGaussian::new(sigma);
            let offsets: Vec<f64> = (0..=u16::MAX).map(|u| f64::from(g.offset(u))).collect();
            let mean = offsets.iter().sum::<f64>() / 65536.0;
            let var = offsets.iter().map(|k| k * k).sum::<f64>() / 65536.0;
            // Var(round(σz)) ≈ σ² + 1/12 for σ ≳ 0.5 (Sheppard); for small σ compute it exactly.
            let exact: f64 = (-40..=40)
                .map(|k: i32| {
                    let k = f64::from(k);
                    k * k * (normal_cdf((k + 0.5) / sigma) - normal_cdf((k - 0.5) / sigma))
                })
                .sum();
            assert!(mean.abs() < 1e-3, "σ {sigma}: mean {mean}");
            assert!(
                (var - exact).abs() < 0.01 * exact.max(0.1),
                "σ {sigma}: variance {var} vs {exact}"
            );
            assert!(
                offsets.windows(2).all(|w| w[0] <= w[1]),
                "the table is an inverse CDF"
            );
        }
        let wide = RoundedGaussian::new(1e6);
        assert_eq!(
            (wide.offset(0), wide.offset(u16::MAX)),
            (-256, 256),
            "offsets stop at what a byte shows"
        );
        assert_eq!(RoundedGaussian::new(1e-9).offset(123), 0);
    }

    #[test]
    fn image_noise_clamps() {
        let mut img = vec![0u8; 1000];
        img.extend(vec![255u8; 1000]);
        add_image_noise(&mut img, 50.0, 1);
        assert!(img[..1000].contains(&0) && img[1000..].contains(&255));
    }
}

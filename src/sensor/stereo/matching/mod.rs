//! Dense stereo matching by semi-global matching (Hirschmüller, "Stereo Processing by Semiglobal
//! Matching and Mutual Information", PAMI 2008) on a rectified grey pair.
//!
//! Steps, in the order [`SgmMatcher::compute_masked`] runs them:
//!
//! 1. **Census transform** ([`census_transform`]): each pixel gets a bit string (u64) with one bit
//!    per neighbour of its `w×h` window (centre excluded, row-major order), set when the neighbour
//!    is darker than the centre. Pixels whose window leaves the image or touches an invalid
//!    (masked) pixel have no census code.
//! 2. **Matching cost**: `C(x, y, k)` = Hamming distance between the left code at `(x, y)` and the
//!    right code at `(x - d, y)`, `d = min_disparity + k`, stored as u8 in a flat volume laid out
//!    `[y][x][k]`. Pairs without a right code cost the maximum (the number of census bits).
//! 3. **Aggregation** along 8 paths (or 4 with [`SgmPaths::Four`]), with `m = min_i L_r(p-r, i)`:
//!    `L_r(p, k) = C(p, k) + min(L_r(p-r, k), L_r(p-r, k±1) + P1, m + P2) - m`,
//!    summed into `S(p, k)`. A forward sweep (top to bottom, left to right)
//!    runs the paths coming from the left, top-left, top and top-right and stores their sum in one
//!    i16 volume; a backward sweep runs the four opposite paths and finishes `S` row by row, so no
//!    per-path volume is ever stored.
//! 4. **Winner-take-all** on `S` for the left image, with an optional **uniqueness** test (the
//!    best cost must be below `(1 - uniqueness_ratio)` times the best cost more than one disparity
//!    away) and **sub-pixel** refinement through the best cost and its two neighbours (parabola
//!    or equiangular fit, [`Subpixel`]).
//! 5. **Left-right consistency**: the right image's winner-take-all uses the same `S` (right
//!    pixel `xr` has the candidates `S(xr + d, d)`, an anti-diagonal; no second aggregation); a
//!    left disparity `d` survives when a right disparity that attains the minimum at `x - d` lies
//!    within `lr_max_diff` of `d` (so ties count as consistent).
//! 6. **Speckle removal** ([`remove_speckles`]): 4-connected regions of similar disparity with at
//!    most `speckle_max_size` pixels are invalidated.
//!
//! Nothing special is done for untextured surfaces: their census costs are flat, so the uniqueness
//! test and the left-right check are what leave holes there (or, occasionally, wrong depths).
//!
//! Disparities are `u_left - u_right` in pixels of the rectified pair (see
//! [`mod@super::rectify`]); invalid pixels are NaN.
//!
//! The code, by concern:
//! - this file: [`DisparityMap`] and the matcher (`SgmMatcher`: its buffers and the steps in
//!   order), [`compute_disparity`];
//! - `settings`: [`SgmSettings`], [`SgmPaths`], [`Subpixel`] and their ranges;
//! - `census`: the census transform (the valid-window mask included) and the Hamming cost volume;
//! - `aggregate`: the two fused sweeps of the path recursion;
//! - `select`: winner-take-all with uniqueness and sub-pixel refinement, and the left-right
//!   check from the same sums;
//! - `speckle`: removing small regions of similar disparity.

mod aggregate;
mod census;
mod select;
mod settings;
mod speckle;

use super::StereoError;

use aggregate::{Aggregation, aggregate};
use census::{Census, census_into, compute_costs};
use select::{lr_consistent, right_minima_row, select_left};
use speckle::remove_speckles_with;

pub use settings::{SgmPaths, SgmSettings, Subpixel};

/// Largest cost volume (pixels × disparities) a matcher allocates: 2^31 entries, i.e. 6 GiB of
/// u8 costs plus i16 sums (640x480 with 64 disparities needs 2^24.2).
const MAX_VOLUME: usize = 1 << 31;

/// A disparity map of the rectified left image: `u_left - u_right` in pixels, NaN where invalid.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Row-major disparities, pixels; NaN = invalid.
    pub data: Vec<f32>,
}

impl DisparityMap {
    /// A map with every pixel invalid.
    pub fn invalid(width: usize, height: usize) -> Self {
        DisparityMap {
            width,
            height,
            data: vec![f32::NAN; width * height],
        }
    }

    /// The disparity at column `x`, row `y`; `None` when invalid or out of the image.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        if x >= self.width || y >= self.height {
            return None;
        }
        self.data.get(y * self.width + x).copied().filter(|d| !d.is_nan())
    }

    /// Number of valid pixels.
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|d| !d.is_nan()).count()
    }

    /// Fraction of valid pixels (0 for an empty map).
    pub fn valid_fraction(&self) -> f64 {
        if self.data.is_empty() {
            0.0
        } else {
            self.valid_count() as f64 / self.data.len() as f64
        }
    }
}

fn check_image(what: &'static str, len: usize, width: usize, height: usize) -> Result<(), StereoError> {
    if width == 0 || height == 0 || width > 1 << 15 || height > 1 << 15 {
        return Err(StereoError::Dimensions {
            width,
            height,
            reason: "each side must be 1..=32768 pixels".into(),
        });
    }
    if len != width * height {
        return Err(StereoError::BufferSize {
            what,
            expected: width * height,
            found: len,
        });
    }
    Ok(())
}

/// A semi-global matcher holding its settings and reusable buffers (about
/// `3 * width * height * num_disparities` bytes), so that repeated frames allocate nothing.
#[derive(Debug, Clone)]
pub(crate) struct SgmMatcher {
    settings: SgmSettings,
    left: Census,
    right: Census,
    cost: Vec<u8>,
    agg: Aggregation,
    right_min: Vec<i16>,
    ring: Vec<i16>,
    labels: Vec<bool>,
    stack: Vec<u32>,
    region: Vec<u32>,
}

impl SgmMatcher {
    /// A matcher with the given settings.
    ///
    /// # Errors
    /// [`StereoError::Setting`] when the settings are invalid ([`SgmSettings::validate`]).
    pub(crate) fn new(settings: SgmSettings) -> Result<Self, StereoError> {
        settings.validate()?;
        let empty = Census {
            width: 0,
            height: 0,
            bits: 0,
            codes: Vec::new(),
            valid: Vec::new(),
        };
        Ok(SgmMatcher {
            settings,
            left: empty.clone(),
            right: empty,
            cost: Vec::new(),
            agg: Aggregation::default(),
            right_min: Vec::new(),
            ring: Vec::new(),
            labels: Vec::new(),
            stack: Vec::new(),
            region: Vec::new(),
        })
    }

    /// Disparities of a rectified grey pair (`width * height` bytes each, row 0 at the top), all
    /// pixels valid.
    ///
    /// # Errors
    /// [`StereoError::Dimensions`] / [`StereoError::BufferSize`] for inconsistent sizes.
    pub(crate) fn compute(
        &mut self,
        left: &[u8],
        right: &[u8],
        width: usize,
        height: usize,
    ) -> Result<DisparityMap, StereoError> {
        self.compute_masked(left, right, None, None, width, height)
    }

    /// Disparities of a rectified grey pair whose pixels may carry no data (`left_valid` /
    /// `right_valid` false, e.g. [`super::RectifiedImage::valid`]); such pixels are never
    /// matched and get no disparity.
    ///
    /// # Errors
    /// [`StereoError::Dimensions`] / [`StereoError::BufferSize`] for inconsistent sizes.
    pub(crate) fn compute_masked(
        &mut self,
        left: &[u8],
        right: &[u8],
        left_valid: Option<&[bool]>,
        right_valid: Option<&[bool]>,
        width: usize,
        height: usize,
    ) -> Result<DisparityMap, StereoError> {
        check_image("left image", left.len(), width, height)?;
        check_image("right image", right.len(), width, height)?;
        for (what, m) in [
            ("left validity mask", left_valid),
            ("right validity mask", right_valid),
        ] {
            if let Some(m) = m {
                check_image(what, m.len(), width, height)?;
            }
        }
        let s = self.settings.clone();
        let nd = s.num_disparities;
        let n = width * height;
        if n * nd > MAX_VOLUME {
            return Err(StereoError::Dimensions {
                width,
                height,
                reason: format!("{nd} disparities need a cost volume above {MAX_VOLUME} entries"),
            });
        }
        for (census, image, mask) in [
            (&mut self.left, left, left_valid),
            (&mut self.right, right, right_valid),
        ] {
            census.width = width;
            census.height = height;
            census.bits = s.census_window[0] * s.census_window[1] - 1;
            census.codes.resize(n, 0);
            census.valid.resize(n, false);
            census_into(
                image,
                width,
                height,
                s.census_window,
                mask,
                &mut census.codes,
                &mut census.valid,
            );
        }
        self.cost.resize(n * nd, 0);
        compute_costs(&self.left, &self.right, s.min_disparity, nd, &mut self.cost);

        let mut map = DisparityMap::invalid(width, height);
        self.right_min.resize(width, i16::MAX);
        self.ring.resize(nd, i16::MAX);
        let SgmMatcher {
            left: lc,
            right: rc,
            cost,
            agg,
            right_min,
            ring,
            ..
        } = self;
        let (lc, rc) = (&*lc, &*rc);
        let min_d = s.min_disparity as f32;
        aggregate(
            cost,
            width,
            height,
            nd,
            s.p1 as i16,
            s.p2 as i16,
            s.paths,
            agg,
            |y, sums| {
                let row_valid = &lc.valid[y * width..(y + 1) * width];
                if s.lr_check {
                    right_minima_row(sums, row_valid, nd, s.min_disparity, ring, right_min);
                }
                let out = &mut map.data[y * width..(y + 1) * width];
                for (x, o) in out.iter_mut().enumerate() {
                    if !row_valid[x] {
                        continue;
                    }
                    let (k, unique) =
                        select_left(&sums[x * nd..(x + 1) * nd], s.subpixel, s.uniqueness_ratio);
                    if !unique {
                        continue;
                    }
                    let d = k + min_d;
                    // The matching right pixel, rounded (truncation of a non-negative value is floor).
                    let xr = x as f32 - d + 0.5;
                    if !(xr >= 0.0 && xr < width as f32) {
                        continue;
                    }
                    let xr = xr as usize;
                    if !rc.valid[y * width + xr] {
                        continue;
                    }
                    if s.lr_check
                        && !lr_consistent(
                            sums,
                            row_valid,
                            nd,
                            s.min_disparity,
                            xr,
                            k,
                            s.lr_max_diff,
                            right_min[xr],
                        )
                    {
                        continue;
                    }
                    *o = d;
                }
            },
        );
        remove_speckles_with(
            &mut map,
            s.speckle_max_size,
            s.speckle_max_diff,
            &mut self.labels,
            &mut self.stack,
            &mut self.region,
        );
        Ok(map)
    }
}

/// One-shot `SgmMatcher::compute`: disparities of a rectified grey pair, all pixels valid.
///
/// # Errors
/// [`StereoError`] for bad settings or inconsistent sizes.
pub fn compute_disparity(
    left: &[u8],
    right: &[u8],
    width: usize,
    height: usize,
    settings: &SgmSettings,
) -> Result<DisparityMap, StereoError> {
    SgmMatcher::new(settings.clone())?.compute(left, right, width, height)
}

/// One-shot [`SgmMatcher::compute_masked`].
///
/// # Errors
/// [`StereoError`] for bad settings or inconsistent sizes.
#[cfg(test)]
pub(crate) fn compute_disparity_masked(
    left: &[u8],
    right: &[u8],
    left_valid: Option<&[bool]>,
    right_valid: Option<&[bool]>,
    width: usize,
    height: usize,
    settings: &SgmSettings,
) -> Result<DisparityMap, StereoError> {
    SgmMatcher::new(settings.clone())?.compute_masked(left, right, left_valid, right_valid, width, height)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn shifted_random_texture_is_matched_exactly() {
        let (w, h) = (96, 40);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let big: Vec<u8> = (0..(w + 20) * h).map(|_| rng.random()).collect();
        // right(x - 6) = left(x): disparity 6 everywhere.
        let left: Vec<u8> = (0..w * h).map(|i| big[(i / w) * (w + 20) + i % w]).collect();
        let right: Vec<u8> = (0..w * h).map(|i| big[(i / w) * (w + 20) + i % w + 6]).collect();
        let settings = SgmSettings {
            min_disparity: 0,
            num_disparities: 16,
            ..Default::default()
        };
        let map = compute_disparity(&left, &right, w, h, &settings).unwrap();
        let valid: Vec<f32> = map.data.iter().copied().filter(|d| !d.is_nan()).collect();
        assert!(valid.len() > w * h / 2, "{} valid", valid.len());
        // Sub-pixel refinement of an exact integer match scatters a little, without bias.
        assert!(valid.iter().all(|&d| (d - 6.0).abs() < 0.5));
        let mean = valid.iter().map(|d| d - 6.0).sum::<f32>() / valid.len() as f32;
        assert!(mean.abs() < 0.02, "mean offset {mean}");
        // Left pixels whose match would lie left of the right image are invalid.
        assert!((0..h).all(|y| map.get(5, y).is_none()));
    }

    #[test]
    fn bad_sizes_and_settings_are_errors() {
        let s = SgmSettings::default();
        let img = vec![0u8; 64 * 48];
        assert!(matches!(
            compute_disparity(&img, &img[1..], 64, 48, &s),
            Err(StereoError::BufferSize { .. })
        ));
        assert!(matches!(
            compute_disparity(&[], &[], 0, 48, &s),
            Err(StereoError::Dimensions { .. })
        ));
        assert!(compute_disparity_masked(&img, &img, Some(&[true; 3]), None, 64, 48, &s).is_err());
        for bad in [
            SgmSettings {
                num_disparities: 0,
                ..s.clone()
            },
            SgmSettings {
                num_disparities: 5000,
                ..s.clone()
            },
            SgmSettings {
                census_window: [10, 7],
                ..s.clone()
            },
            SgmSettings {
                census_window: [9, 9],
                ..s.clone()
            },
            SgmSettings {
                p1: 50,
                p2: 10,
                ..s.clone()
            },
            SgmSettings {
                p2: 5000,
                ..s.clone()
            },
            SgmSettings {
                lr_max_diff: f32::NAN,
                ..s.clone()
            },
            SgmSettings {
                uniqueness_ratio: 1.0,
                ..s.clone()
            },
            SgmSettings {
                speckle_max_diff: -1.0,
                ..s.clone()
            },
        ] {
            assert!(SgmMatcher::new(bad).is_err());
        }
        // A cost volume too large to allocate is refused up front.
        let big = vec![0u8; 8192 * 512];
        let wide = SgmSettings {
            num_disparities: 1024,
            ..s.clone()
        };
        assert!(matches!(
            compute_disparity(&big, &big, 8192, 512, &wide),
            Err(StereoError::Dimensions { .. })
        ));
        // An image smaller than the census window is all invalid, not a panic.
        let tiny = compute_disparity(&[1, 2, 3, 4], &[1, 2, 3, 4], 2, 2, &s).unwrap();
        assert_eq!(tiny.valid_count(), 0);
    }
}

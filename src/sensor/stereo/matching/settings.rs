//! The matcher's settings ([`SgmSettings`]: disparity range, census window, penalties, paths,
//! sub-pixel fit, checks, speckles) and their ranges.

use super::StereoError;
use serde::{Deserialize, Serialize};

/// Which aggregation paths SGM uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SgmPaths {
    /// Horizontal and vertical paths (left, right, top, bottom).
    Four,
    /// The four of [`SgmPaths::Four`] plus the four diagonals.
    Eight,
}

/// How the winning integer disparity is refined from the aggregated costs `a, b, c` at the
/// disparities `k - 1, k, k + 1` (offset in pixels, within ±0.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Subpixel {
    /// No refinement: integer disparities.
    None,
    /// Vertex of the parabola through the three costs: `(a - c) / (2 (a - 2b + c))`.
    Parabola,
    /// Vertex of the symmetric V through them (equiangular fit, suited to L1-like costs such as
    /// Hamming distances): `(a - c) / (2 (max(a, c) - b))`.
    Equiangular,
}

/// Settings of the semi-global matcher. Units are pixels for disparities and census-bit counts
/// (Hamming distances) for the penalties.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SgmSettings {
    /// Smallest disparity searched, pixels (default -40: with `num_disparities` 64 this covers
    /// depths 0.67–1.71 m for the default rig, whose rectified disparities are offset by 81 px;
    /// see `super::StereoRectification::disparity_search_range`).
    pub min_disparity: i32,
    /// Number of disparities searched, `min_disparity .. min_disparity + num_disparities`
    /// (default 64; 1..=1024).
    pub num_disparities: usize,
    /// Census window `[width, height]`, odd sizes, at most 64 neighbours (default `[7, 5]`,
    /// 34 bits: on synthetic slanted and fronto-parallel planes it matched or beat `[9, 7]`).
    pub census_window: [usize; 2],
    /// Penalty for a disparity change of one pixel between neighbours (default 10).
    pub p1: u16,
    /// Penalty for larger disparity jumps, `p1 <= p2 <= 2000` (default 120).
    pub p2: u16,
    /// Aggregation paths (default [`SgmPaths::Eight`]).
    pub paths: SgmPaths,
    /// Sub-pixel refinement of the winning disparity (default [`Subpixel::Equiangular`]: on
    /// synthetic planes at 0.9–1.2 m its median depth error was up to 40 % below the parabola's,
    /// which SGM's smoothing pulls toward integer disparities more).
    pub subpixel: Subpixel,
    /// Left-right consistency check (default true).
    pub lr_check: bool,
    /// Largest accepted difference between left and right disparities, pixels (default 1).
    pub lr_max_diff: f32,
    /// Uniqueness margin in 0..1: the best aggregated cost must be at most `1 - ratio` times the
    /// best cost more than one disparity away; 0 disables (default 0.05).
    pub uniqueness_ratio: f32,
    /// Regions of similar disparity with at most this many pixels are removed; 0 disables
    /// (default 150).
    pub speckle_max_size: usize,
    /// Largest disparity step inside one speckle region, pixels (default 1).
    pub speckle_max_diff: f32,
}

impl Default for SgmSettings {
    fn default() -> Self {
        SgmSettings {
            min_disparity: -40,
            num_disparities: 64,
            census_window: [7, 5],
            p1: 10,
            p2: 120,
            paths: SgmPaths::Eight,
            subpixel: Subpixel::Equiangular,
            lr_check: true,
            lr_max_diff: 1.0,
            uniqueness_ratio: 0.05,
            speckle_max_size: 150,
            speckle_max_diff: 1.0,
        }
    }
}

impl SgmSettings {
    /// Checks every field's range (documented on the field).
    ///
    /// # Errors
    /// [`StereoError::Setting`] naming the first offending field.
    pub fn validate(&self) -> Result<(), StereoError> {
        if !(1..=1024).contains(&self.num_disparities) {
            return Err(StereoError::setting(
                "num_disparities",
                format!("1..=1024, found {}", self.num_disparities),
            ));
        }
        if self.min_disparity.unsigned_abs() > 1 << 15 {
            return Err(StereoError::setting(
                "min_disparity",
                format!("|min_disparity| <= 32768, found {}", self.min_disparity),
            ));
        }
        check_census_window(self.census_window)?;
        if self.p1 > self.p2 || self.p2 > MAX_P2 {
            return Err(StereoError::setting(
                "p1/p2",
                format!("p1 <= p2 <= {MAX_P2}, found p1 = {}, p2 = {}", self.p1, self.p2),
            ));
        }
        if !(self.lr_max_diff.is_finite() && self.lr_max_diff >= 0.0) {
            return Err(StereoError::setting(
                "lr_max_diff",
                format!("pixels >= 0, found {}", self.lr_max_diff),
            ));
        }
        if !(0.0..1.0).contains(&self.uniqueness_ratio) {
            return Err(StereoError::setting(
                "uniqueness_ratio",
                format!("0 <= ratio < 1, found {}", self.uniqueness_ratio),
            ));
        }
        if !(self.speckle_max_diff.is_finite() && self.speckle_max_diff >= 0.0) {
            return Err(StereoError::setting(
                "speckle_max_diff",
                format!("pixels >= 0, found {}", self.speckle_max_diff),
            ));
        }
        Ok(())
    }
}

/// Largest accepted `p2`: keeps the sum of 8 path costs (each at most 64 + p2) inside i16.
const MAX_P2: u16 = 2000;

pub(super) fn check_census_window([w, h]: [usize; 2]) -> Result<(), StereoError> {
    if w % 2 == 0 || h % 2 == 0 || w * h < 2 || w * h - 1 > 64 {
        return Err(StereoError::setting(
            "census_window",
            format!("odd width and height with 1..=64 neighbours, found {w}x{h}"),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partial_settings_load_with_defaults() {
        let s: SgmSettings =
            serde_json::from_str(r#"{"p2": 200, "paths": "four", "subpixel": "equiangular"}"#).unwrap();
        assert_eq!(s.subpixel, Subpixel::Equiangular);
        assert_eq!(s.p2, 200);
        assert_eq!(s.paths, SgmPaths::Four);
        assert_eq!(s.num_disparities, 64);
    }
}

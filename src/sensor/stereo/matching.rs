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

use super::StereoError;
use rayon::prelude::*;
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

fn check_census_window([w, h]: [usize; 2]) -> Result<(), StereoError> {
    if w % 2 == 0 || h % 2 == 0 || w * h < 2 || w * h - 1 > 64 {
        return Err(StereoError::setting(
            "census_window",
            format!("odd width and height with 1..=64 neighbours, found {w}x{h}"),
        ));
    }
    Ok(())
}

/// Largest cost volume (pixels × disparities) a matcher allocates: 2^31 entries, i.e. 6 GiB of
/// u8 costs plus i16 sums (640x480 with 64 disparities needs 2^24.2).
const MAX_VOLUME: usize = 1 << 31;
/// Largest accepted `p2`: keeps the sum of 8 path costs (each at most 64 + p2) inside i16.
const MAX_P2: u16 = 2000;
/// Pad value around each per-pixel cost vector (large, but `SENTINEL + p1` still fits in i16).
const SENTINEL: i16 = i16::MAX / 2;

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

/// The census transform of an image (see the module docs for the bit layout).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Census {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Number of bits in each code (`window width * window height - 1`).
    pub bits: usize,
    /// Row-major census codes (0 where invalid).
    pub codes: Vec<u64>,
    /// Row-major: true where the whole window is inside the image and valid.
    pub valid: Vec<bool>,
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

/// The census transform of a grey image (`width * height` bytes) with a `[w, h]` window (odd
/// sizes, at most 64 neighbours); `valid` optionally masks pixels that carry no image data.
///
/// # Errors
/// [`StereoError::Dimensions`] / [`StereoError::BufferSize`] for inconsistent sizes,
/// [`StereoError::Setting`] for a bad window.
#[cfg(test)]
pub(crate) fn census_transform(
    image: &[u8],
    width: usize,
    height: usize,
    window: [usize; 2],
    valid: Option<&[bool]>,
) -> Result<Census, StereoError> {
    check_image("image", image.len(), width, height)?;
    if let Some(v) = valid {
        check_image("validity mask", v.len(), width, height)?;
    }
    check_census_window(window)?;
    let mut census = Census {
        width,
        height,
        bits: window[0] * window[1] - 1,
        codes: vec![0; width * height],
        valid: vec![false; width * height],
    };
    census_into(
        image,
        width,
        height,
        window,
        valid,
        &mut census.codes,
        &mut census.valid,
    );
    Ok(census)
}

/// The census transform into preallocated buffers (sizes already checked).
fn census_into(
    image: &[u8],
    width: usize,
    height: usize,
    window: [usize; 2],
    mask: Option<&[bool]>,
    codes: &mut [u64],
    valid: &mut [bool],
) {
    let (hw, hh) = (window[0] / 2, window[1] / 2);
    codes.fill(0);
    erode_mask(mask, width, height, hw, hh, valid);
    if width < window[0] || height < window[1] {
        return;
    }
    let offsets: Vec<(isize, isize)> = (-(hh as isize)..=hh as isize)
        .flat_map(|dy| (-(hw as isize)..=hw as isize).map(move |dx| (dx, dy)))
        .filter(|&o| o != (0, 0))
        .collect();
    let inner = width - 2 * hw;
    codes
        .par_chunks_mut(width)
        .enumerate()
        .skip(hh)
        .take(height - 2 * hh)
        .for_each_init(
            || vec![0u8; inner],
            |bytes, (y, row)| {
                let centre = &image[y * width + hw..y * width + hw + inner];
                let out = &mut row[hw..hw + inner];
                // Eight comparisons are packed into a byte per pixel (vectorises over x), then the
                // bytes are shifted into the u64 codes.
                for group in offsets.chunks(8) {
                    bytes.fill(0);
                    for &(dx, dy) in group {
                        let start = ((y as isize + dy) * width as isize + hw as isize + dx) as usize;
                        let nb = &image[start..start + inner];
                        for ((b, &n), &c) in bytes.iter_mut().zip(nb).zip(centre) {
                            *b = (*b << 1) | u8::from(n < c);
                        }
                    }
                    let shift = group.len() as u32;
                    for (o, &b) in out.iter_mut().zip(bytes.iter()) {
                        *o = (*o << shift) | b as u64;
                    }
                }
            },
        );
    for (c, &v) in codes.iter_mut().zip(valid.iter()) {
        if !v {
            *c = 0;
        }
    }
}

/// Marks as valid the pixels whose whole `(2hw+1)×(2hh+1)` window is inside the image and valid
/// in `mask` (all pixels when `mask` is `None`).
fn erode_mask(mask: Option<&[bool]>, width: usize, height: usize, hw: usize, hh: usize, out: &mut [bool]) {
    // Horizontal pass: count invalid pixels in a sliding window (outside the image counts).
    let mut horiz = vec![false; width * height];
    for y in 0..height {
        let row_ok = |x: isize| -> bool {
            x >= 0 && (x as usize) < width && mask.is_none_or(|m| m[y * width + x as usize])
        };
        let mut bad = (-(hw as isize)..=hw as isize).filter(|&x| !row_ok(x)).count();
        for x in 0..width {
            horiz[y * width + x] = bad == 0;
            bad += usize::from(!row_ok(x as isize + hw as isize + 1));
            bad -= usize::from(!row_ok(x as isize - hw as isize));
        }
    }
    // Vertical pass over the horizontal result.
    for x in 0..width {
        let col_ok = |y: isize| -> bool { y >= 0 && (y as usize) < height && horiz[y as usize * width + x] };
        let mut bad = (-(hh as isize)..=hh as isize).filter(|&y| !col_ok(y)).count();
        for y in 0..height {
            out[y * width + x] = bad == 0;
            bad += usize::from(!col_ok(y as isize + hh as isize + 1));
            bad -= usize::from(!col_ok(y as isize - hh as isize));
        }
    }
}

/// Fills the cost volume `[y][x][k]` with Hamming distances (u8).
fn compute_costs(left: &Census, right: &Census, min_d: i32, nd: usize, cost: &mut [u8]) {
    let w = left.width;
    let max_cost = left.bits as u8;
    // Right codes of a row, padded and reversed so that the codes for k = 0..nd of left pixel x
    // are contiguous and in increasing k: index j = j0(x) + k.
    let pad = min_d.unsigned_abs() as usize + nd;
    let len = w + 2 * pad;
    cost.par_chunks_mut(w * nd).enumerate().for_each_init(
        || (vec![0u64; len], vec![0u8; len]),
        |(codes_rev, pen_rev), (y, row)| {
            codes_rev.fill(0);
            pen_rev.fill(max_cost);
            for xr in 0..w {
                let j = len - 1 - (xr + pad);
                codes_rev[j] = right.codes[y * w + xr];
                pen_rev[j] = if right.valid[y * w + xr] { 0 } else { max_cost };
            }
            for (x, out) in row.chunks_exact_mut(nd).enumerate() {
                let p = y * w + x;
                if !left.valid[p] {
                    out.fill(max_cost);
                    continue;
                }
                let cl = left.codes[p];
                let j0 = (len as isize - 1 - pad as isize - x as isize + min_d as isize) as usize;
                let codes = &codes_rev[j0..j0 + nd];
                let pens = &pen_rev[j0..j0 + nd];
                for ((c, &r), &pen) in out.iter_mut().zip(codes).zip(pens) {
                    *c = ((cl ^ r).count_ones() as u8).max(pen);
                }
            }
        },
    );
}

/// How [`path_step`] stores its result in the accumulator.
const ACC_INIT: u8 = 0;
/// `acc += L`.
const ACC_ADD: u8 = 1;
/// `acc = base + L`.
const ACC_BASE: u8 = 2;

/// One step of the SGM recursion for one path at one pixel: `prev` holds `L_r(p - r, ·)` padded
/// with one [`SENTINEL`] on each side (length `n + 2`), `cur` receives `L_r(p, ·)` in the same
/// padded layout, and `acc` (length `n`) receives it according to `MODE` ([`ACC_INIT`]: `acc = L`,
/// [`ACC_ADD`]: `acc += L`, [`ACC_BASE`]: `acc = base + L`). Returns `min_k L_r(p, k)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn path_step<const MODE: u8>(
    cost: &[u8],
    prev: &[i16],
    prev_min: i16,
    p1: i16,
    p2: i16,
    cur: &mut [i16],
    acc: &mut [i16],
    base: &[i16],
) -> i16 {
    let n = cost.len();
    let prev = &prev[..n + 2];
    let cur = &mut cur[1..n + 1];
    let acc = &mut acc[..n];
    let base = if MODE == ACC_BASE { &base[..n] } else { base };
    let jump = prev_min + p2;
    let mut mn = i16::MAX;
    for i in 0..n {
        let m = prev[i + 1].min(prev[i].min(prev[i + 2]) + p1).min(jump);
        let v = cost[i] as i16 + (m - prev_min);
        cur[i] = v;
        acc[i] = match MODE {
            ACC_INIT => v,
            ACC_ADD => acc[i] + v,
            _ => base[i] + v,
        };
        mn = mn.min(v);
    }
    mn
}

/// One row of a non-horizontal path (vertical or diagonal): `L_r` of every pixel of the row from
/// the previous row of the same path (`prev_costs`/`prev_mins`, padded per pixel with stride
/// `nd + 2`), whose predecessor of pixel `x` is `x + dx`; `None` for the first row of a sweep.
/// Adds the row's costs into `acc` (`[x][k]`). Not inlined, so that the inner disparity loop is
/// vectorised without aliasing doubts (every buffer is a separate argument).
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn path_row(
    cost_row: &[u8],
    prev: Option<(&[i16], &[i16])>,
    dx: isize,
    p1: i16,
    p2: i16,
    zero: &[i16],
    cur_costs: &mut [i16],
    cur_mins: &mut [i16],
    acc: &mut [i16],
) {
    let stride = zero.len();
    let nd = stride - 2;
    let width = cur_mins.len();
    for x in 0..width {
        let xp = x as isize + dx;
        let (pp, pm) = match prev {
            Some((costs, mins)) if xp >= 0 && (xp as usize) < width => {
                let xp = xp as usize;
                (&costs[xp * stride..(xp + 1) * stride], mins[xp])
            }
            _ => (zero, 0),
        };
        let c = &cost_row[x * nd..(x + 1) * nd];
        let out = &mut cur_costs[x * stride..(x + 1) * stride];
        cur_mins[x] = path_step::<ACC_ADD>(c, pp, pm, p1, p2, out, &mut acc[x * nd..(x + 1) * nd], &[]);
    }
}

/// One row of the horizontal path, left to right (`reverse == false`) or right to left, written
/// into `acc` as `L` (`base == None`) or `base + L`. `a` and `b` are two padded per-pixel
/// buffers (length `nd + 2`, sentinel ends) that alternate as previous and current pixel.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn horizontal_row(
    cost_row: &[u8],
    reverse: bool,
    p1: i16,
    p2: i16,
    zero: &[i16],
    a: &mut [i16],
    b: &mut [i16],
    acc: &mut [i16],
    base: Option<&[i16]>,
) {
    let nd = zero.len() - 2;
    let width = cost_row.len() / nd;
    let mut step = |i: usize, prev: &[i16], prev_min: i16, cur: &mut [i16]| -> i16 {
        let x = if reverse { width - 1 - i } else { i };
        let c = &cost_row[x * nd..(x + 1) * nd];
        let out = &mut acc[x * nd..(x + 1) * nd];
        match base {
            Some(base) => {
                path_step::<ACC_BASE>(c, prev, prev_min, p1, p2, cur, out, &base[x * nd..(x + 1) * nd])
            }
            None => path_step::<ACC_INIT>(c, prev, prev_min, p1, p2, cur, out, &[]),
        }
    };
    if width == 0 {
        return;
    }
    // Pixels alternate between the two buffers with fixed roles, so the compiler sees that the
    // previous and current costs never overlap.
    let mut m = step(0, zero, 0, a);
    let mut i = 1;
    while i + 1 < width {
        m = step(i, a, m, b);
        m = step(i + 1, b, m, a);
        i += 2;
    }
    if i < width {
        step(i, a, m, b);
    }
}

/// A row of per-pixel padded path costs plus their minima.
#[derive(Debug, Clone, Default)]
struct PathRow {
    costs: Vec<i16>,
    mins: Vec<i16>,
}

impl PathRow {
    fn reset(&mut self, width: usize, stride: usize) {
        self.costs.clear();
        self.costs.resize(width * stride, SENTINEL);
        self.mins.clear();
        self.mins.resize(width, 0);
    }
}

/// Reusable buffers of the aggregation (so that repeated frames allocate nothing).
#[derive(Debug, Clone, Default)]
struct Aggregation {
    /// Forward-sweep sums, `[y][x][k]`.
    forward: Vec<i16>,
    /// Completed sums of the current row in the backward sweep, `[x][k]`.
    row_sum: Vec<i16>,
    /// Previous / current rows of the three non-horizontal paths.
    prev: [PathRow; 3],
    cur: [PathRow; 3],
    /// Horizontal path: two alternating per-pixel buffers.
    h_a: Vec<i16>,
    h_b: Vec<i16>,
    /// Padded zero costs: the predecessor of a path's first pixel.
    zero: Vec<i16>,
}

/// Runs both sweeps; `on_row(y, sums)` receives each row's completed aggregated costs
/// (`[x][k]`, `width * nd` values) in the order y = height-1 down to 0.
///
/// Forward sweep (rows top to bottom): horizontal path from the left, vertical from the top,
/// diagonals from the top-left and top-right. Backward sweep (rows bottom to top): horizontal from
/// the right, vertical from the bottom, diagonals from the bottom-left and bottom-right.
#[allow(clippy::too_many_arguments)]
fn aggregate(
    cost: &[u8],
    width: usize,
    height: usize,
    nd: usize,
    p1: i16,
    p2: i16,
    paths: SgmPaths,
    agg: &mut Aggregation,
    mut on_row: impl FnMut(usize, &[i16]),
) {
    let stride = nd + 2;
    let npaths = if paths == SgmPaths::Eight { 3 } else { 1 };
    // Every entry of these is written before it is read: no clearing.
    agg.forward.resize(width * height * nd, 0);
    agg.row_sum.resize(width * nd, 0);
    agg.zero.clear();
    agg.zero.resize(stride, 0);
    agg.zero[0] = SENTINEL;
    agg.zero[stride - 1] = SENTINEL;
    agg.h_a.clone_from(&agg.zero);
    agg.h_b.clone_from(&agg.zero);
    let Aggregation {
        forward,
        row_sum,
        prev,
        cur,
        h_a,
        h_b,
        zero,
    } = agg;
    let row_len = width * nd;

    for sweep_forward in [true, false] {
        for r in prev.iter_mut().chain(cur.iter_mut()) {
            r.reset(width, stride);
        }
        for i in 0..height {
            let y = if sweep_forward { i } else { height - 1 - i };
            let cost_row = &cost[y * row_len..(y + 1) * row_len];
            let (acc, base): (&mut [i16], Option<&[i16]>) = if sweep_forward {
                (&mut forward[y * row_len..(y + 1) * row_len], None)
            } else {
                (&mut row_sum[..], Some(&forward[y * row_len..(y + 1) * row_len]))
            };
            horizontal_row(cost_row, !sweep_forward, p1, p2, zero, h_a, h_b, acc, base);
            // Path 0 comes from the same column of the previous row, 1 from the column to the
            // left, 2 from the column to the right.
            for (k, dx) in [0isize, -1, 1].into_iter().enumerate().take(npaths) {
                let before = (i > 0).then(|| (&prev[k].costs[..], &prev[k].mins[..]));
                let PathRow { costs, mins } = &mut cur[k];
                path_row(cost_row, before, dx, p1, p2, zero, costs, mins, acc);
            }
            std::mem::swap(prev, cur);
            if !sweep_forward {
                on_row(y, row_sum);
            }
        }
    }
}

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
fn select_left(s: &[i16], subpixel: Subpixel, uniqueness_ratio: f32) -> (f32, bool) {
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
fn right_minima_row(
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
fn lr_consistent(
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

/// Invalidates (sets to NaN) every 4-connected region of pixels whose neighbouring disparities
/// differ by at most `max_diff` and that has at most `max_size` pixels. Returns how many pixels
/// were invalidated. `max_size == 0` does nothing.
///
/// # Errors
/// [`StereoError::BufferSize`] when `map.data` is not `width * height` long.
#[cfg(test)]
pub(crate) fn remove_speckles(
    map: &mut DisparityMap,
    max_size: usize,
    max_diff: f32,
) -> Result<usize, StereoError> {
    if map.data.len() != map.width * map.height {
        return Err(StereoError::BufferSize {
            what: "disparity map",
            expected: map.width * map.height,
            found: map.data.len(),
        });
    }
    let mut labels = Vec::new();
    let mut stack = Vec::new();
    let mut region = Vec::new();
    Ok(remove_speckles_with(
        map,
        max_size,
        max_diff,
        &mut labels,
        &mut stack,
        &mut region,
    ))
}

fn remove_speckles_with(
    map: &mut DisparityMap,
    max_size: usize,
    max_diff: f32,
    labels: &mut Vec<bool>,
    stack: &mut Vec<u32>,
    region: &mut Vec<u32>,
) -> usize {
    if max_size == 0 {
        return 0;
    }
    let (w, h) = (map.width, map.height);
    let data = &mut map.data;
    labels.clear();
    labels.resize(w * h, false);
    let mut removed = 0;
    for start in 0..w * h {
        if labels[start] || data[start].is_nan() {
            continue;
        }
        labels[start] = true;
        stack.clear();
        region.clear();
        stack.push(start as u32);
        while let Some(p) = stack.pop() {
            let p = p as usize;
            region.push(p as u32);
            let d = data[p];
            let (x, y) = (p % w, p / w);
            let neighbours = [
                (x > 0).then(|| p - 1),
                (x + 1 < w).then(|| p + 1),
                (y > 0).then(|| p - w),
                (y + 1 < h).then(|| p + w),
            ];
            for q in neighbours.into_iter().flatten() {
                if !labels[q] && !data[q].is_nan() && (data[q] - d).abs() <= max_diff {
                    labels[q] = true;
                    stack.push(q as u32);
                }
            }
        }
        if region.len() <= max_size {
            for &p in region.iter() {
                data[p as usize] = f32::NAN;
            }
            removed += region.len();
        }
    }
    removed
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
    use proptest::prelude::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Straightforward SGM sums: each path run on its own in i32 along its direction.
    fn naive_sums(cost: &[u8], w: usize, h: usize, nd: usize, p1: i32, p2: i32, paths: SgmPaths) -> Vec<i32> {
        let mut dirs = vec![(1isize, 0isize), (-1, 0), (0, 1), (0, -1)];
        if paths == SgmPaths::Eight {
            dirs.extend([(1, 1), (-1, 1), (1, -1), (-1, -1)]);
        }
        let mut total = vec![0i32; w * h * nd];
        for (dx, dy) in dirs {
            let mut l = vec![0i32; w * h * nd];
            // Visit pixels so that p - r is always done before p.
            let ys: Vec<usize> = if dy > 0 {
                (0..h).collect()
            } else if dy < 0 {
                (0..h).rev().collect()
            } else {
                (0..h).collect()
            };
            let xs: Vec<usize> = if dx > 0 {
                (0..w).collect()
            } else if dx < 0 {
                (0..w).rev().collect()
            } else {
                (0..w).collect()
            };
            for &y in &ys {
                for &x in &xs {
                    let p = y * w + x;
                    let (px, py) = (x as isize - dx, y as isize - dy);
                    let inside = px >= 0 && py >= 0 && (px as usize) < w && (py as usize) < h;
                    for k in 0..nd {
                        let c = cost[p * nd + k] as i32;
                        l[p * nd + k] = if inside {
                            let q = (py as usize * w + px as usize) * nd;
                            let prev = &l[q..q + nd];
                            let mn = *prev.iter().min().unwrap();
                            let mut m = prev[k].min(mn + p2);
                            if k > 0 {
                                m = m.min(prev[k - 1] + p1);
                            }
                            if k + 1 < nd {
                                m = m.min(prev[k + 1] + p1);
                            }
                            c + m - mn
                        } else {
                            c
                        };
                    }
                }
            }
            for (t, v) in total.iter_mut().zip(&l) {
                *t += v;
            }
        }
        total
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn fused_sweeps_equal_naive_paths(
            w in 1usize..9, h in 1usize..7, nd in 1usize..7, seed in 0u64..1000,
            p1 in 0i16..12, extra in 0i16..60, eight in any::<bool>(),
        ) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let cost: Vec<u8> = (0..w * h * nd).map(|_| rng.random_range(0..=62)).collect();
            let paths = if eight { SgmPaths::Eight } else { SgmPaths::Four };
            let p2 = p1 + extra;
            let mut got = vec![0i32; w * h * nd];
            let mut agg = Aggregation::default();
            let mut rows_seen = Vec::new();
            aggregate(&cost, w, h, nd, p1, p2, paths, &mut agg, |y, sums| {
                rows_seen.push(y);
                for (g, &s) in got[y * w * nd..(y + 1) * w * nd].iter_mut().zip(sums) {
                    *g = s as i32;
                }
            });
            prop_assert_eq!(rows_seen, (0..h).rev().collect::<Vec<_>>());
            prop_assert_eq!(got, naive_sums(&cost, w, h, nd, p1 as i32, p2 as i32, paths));
        }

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
    fn census_bits_follow_the_window_order() {
        // 3x3 window: the centre 50 is brighter than its top-left (10) and bottom-right (20)
        // neighbours only; row-major order puts top-left in the highest of the 8 bits.
        let img = [10, 90, 90, 90, 50, 90, 90, 90, 20];
        let c = census_transform(&img, 3, 3, [3, 3], None).unwrap();
        assert_eq!(c.bits, 8);
        assert_eq!(c.codes[4], 0b1000_0001);
        assert_eq!(
            c.valid,
            vec![false, false, false, false, true, false, false, false, false]
        );
        // A 9x7 code uses 62 bits; a masked pixel in the window invalidates the code.
        let img: Vec<u8> = (0..20 * 15).map(|i| (i * 37 % 255) as u8).collect();
        let mut mask = vec![true; 300];
        let c = census_transform(&img, 20, 15, [9, 7], Some(&mask)).unwrap();
        assert!(c.valid[7 * 20 + 10]);
        assert!(c.codes.iter().all(|&v| v < 1 << 62));
        mask[5 * 20 + 13] = false;
        let c = census_transform(&img, 20, 15, [9, 7], Some(&mask)).unwrap();
        assert!(!c.valid[7 * 20 + 10] && !c.valid[8 * 20 + 17] && c.valid[9 * 20 + 8]);
        assert!(census_transform(&img, 20, 15, [8, 7], None).is_err());
        assert!(census_transform(&img, 20, 15, [11, 7], None).is_err());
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

    #[test]
    fn speckles_are_removed_and_large_regions_kept() {
        let (w, h) = (12, 8);
        let mut map = DisparityMap {
            width: w,
            height: h,
            data: vec![5.0; w * h],
        };
        // A 2x2 island of a different disparity and a lone pixel.
        for (x, y) in [(3, 3), (4, 3), (3, 4), (4, 4)] {
            map.data[y * w + x] = 20.0;
        }
        map.data[7 * w + 11] = 40.0;
        let removed = remove_speckles(&mut map, 4, 1.0).unwrap();
        assert_eq!(removed, 5);
        assert_eq!(map.valid_count(), w * h - 5);
        assert_eq!(map.get(0, 0), Some(5.0));
        assert_eq!(map.get(3, 3), None);
        assert_eq!(remove_speckles(&mut map, 0, 1.0).unwrap(), 0);
        let mut broken = DisparityMap {
            width: 3,
            height: 3,
            data: vec![1.0; 4],
        };
        assert!(remove_speckles(&mut broken, 4, 1.0).is_err());
        assert_eq!(broken.get(2, 2), None);
    }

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

//! The census transform (one bit per window neighbour darker than the centre, invalid where the
//! window leaves the image or the valid pixels) and the matching cost volume of Hamming distances
//! between left and right codes.

#[cfg(test)]
use super::{StereoError, check_image, settings::check_census_window};
use rayon::prelude::*;

/// The census transform of an image (see the [`matching`](super) module docs for the bit layout).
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
pub(super) fn census_into(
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
pub(super) fn compute_costs(left: &Census, right: &Census, min_d: i32, nd: usize, cost: &mut [u8]) {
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

#[cfg(test)]
mod tests {
    use super::*;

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
}

//! Speckle removal: 4-connected regions of similar disparity with few pixels are invalidated.

use super::DisparityMap;
#[cfg(test)]
use super::StereoError;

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

pub(super) fn remove_speckles_with(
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

#[cfg(test)]
mod tests {
    use super::*;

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
}

//! Procedural package prints: the texture images the stereo camera sees.
//!
//! A print is the package's base colour with shapes in the ink colour (blocks, discs, lines of
//! "text") at the package's typical feature size; `texture_contrast` scales how far the ink departs
//! from the base colour (0 = a uniform surface, 1 = full-strength print). A faint paper/foil grain
//! is added everywhere. Deterministic for a seed.

use crate::world::objects::Appearance;
use rand::{Rng, SeedableRng};

/// An RGB image, row-major, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct RgbImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// Pixels, row-major RGB.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// Encodes as PNG.
    pub(crate) fn to_png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        let encoder = image::codecs::png::PngEncoder::new(&mut out);
        image::ImageEncoder::write_image(
            encoder,
            &self.data,
            self.width as u32,
            self.height as u32,
            image::ExtendedColorType::Rgb8,
        )
        .expect("encoding an in-memory RGB buffer of matching size cannot fail");
        out
    }
}

/// Renders a print of `size_px` x `size_px` pixels that covers `extent_mm` millimetres of package.
pub(crate) fn print_texture(appearance: &Appearance, extent_mm: f64, size_px: usize, seed: u64) -> RgbImage {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let px_per_mm = size_px as f64 / extent_mm.max(1.0);
    let feature_px = (appearance.texture_scale_mm * px_per_mm).max(1.5);
    let base = appearance.rgb;
    let ink = appearance.ink_rgb;
    let c = appearance.texture_contrast;
    // Per-pixel mixing weight of the ink, 0..1.
    let mut ink_weight = vec![0.0f32; size_px * size_px];
    let area = (size_px * size_px) as f64;
    let n_shapes = ((area / (feature_px * feature_px)) * 0.35).ceil() as usize;
    for _ in 0..n_shapes {
        let kind = rng.random_range(0..3);
        let cx = rng.random_range(0.0..size_px as f64);
        let cy = rng.random_range(0.0..size_px as f64);
        let strength = rng.random_range(0.4..1.0) as f32;
        let (hw, hh) = match kind {
            0 => (
                feature_px * rng.random_range(0.3..1.2),
                feature_px * rng.random_range(0.3..1.2),
            ),
            1 => (feature_px * rng.random_range(0.3..0.8), 0.0),
            _ => (
                feature_px * rng.random_range(1.5..4.0),
                feature_px * rng.random_range(0.12..0.25),
            ),
        };
        let r = hw.max(hh).ceil() as i64 + 1;
        for y in (cy as i64 - r).max(0)..(cy as i64 + r).min(size_px as i64) {
            for x in (cx as i64 - r).max(0)..(cx as i64 + r).min(size_px as i64) {
                let (dx, dy) = (x as f64 - cx, y as f64 - cy);
                let inside = match kind {
                    1 => dx * dx + dy * dy <= hw * hw,
                    _ => dx.abs() <= hw && dy.abs() <= hh,
                };
                if inside {
                    let w = &mut ink_weight[y as usize * size_px + x as usize];
                    *w = w.max(strength);
                }
            }
        }
    }
    let mut data = Vec::with_capacity(size_px * size_px * 3);
    for w in ink_weight {
        let grain = rng.random_range(-0.03..0.03);
        for ch in 0..3 {
            let v = base[ch] + c * w as f64 * (ink[ch] - base[ch]) + grain * (0.25 + c);
            data.push((v.clamp(0.0, 1.0) * 255.0).round() as u8);
        }
    }
    RgbImage {
        width: size_px,
        height: size_px,
        data,
    }
}

/// A stable seed from a name (FNV-1a), so each object's print is the same in every run.
pub(crate) fn name_seed(name: &str) -> u64 {
    name.bytes().fold(0xcbf29ce484222325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x100000001b3)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn appearance(contrast: f64) -> Appearance {
        Appearance {
            rgb: [0.9, 0.9, 0.9],
            ink_rgb: [0.1, 0.1, 0.1],
            texture_contrast: contrast,
            texture_scale_mm: 6.0,
            specular: 0.1,
        }
    }

    fn grey_std(img: &RgbImage) -> f64 {
        let g: Vec<f64> = img
            .data
            .chunks(3)
            .map(|p| p.iter().map(|&v| v as f64).sum::<f64>() / 3.0)
            .collect();
        let m = g.iter().sum::<f64>() / g.len() as f64;
        (g.iter().map(|v| (v - m).powi(2)).sum::<f64>() / g.len() as f64).sqrt()
    }

    #[test]
    fn contrast_controls_texture_strength_and_is_deterministic() {
        let low = print_texture(&appearance(0.05), 100.0, 128, 1);
        let high = print_texture(&appearance(0.8), 100.0, 128, 1);
        assert!(
            grey_std(&high) > 5.0 * grey_std(&low),
            "{} vs {}",
            grey_std(&high),
            grey_std(&low)
        );
        assert_eq!(high, print_texture(&appearance(0.8), 100.0, 128, 1));
        assert!(high.to_png().starts_with(&[0x89, b'P', b'N', b'G']));
    }
}

//! Labels in an 8x8 bitmap font (the public-domain IBM VGA glyphs of `font8x8`), scaled by whole
//! pixels: no system fonts, the same pixels on every machine. Public so every raster figure of
//! meshgaze (these and the rater study's score plot) draws its labels with this one drawer.

use font8x8::legacy::BASIC_LEGACY;
use image::{Rgb, RgbImage};

/// Glyph cell size in pixels before scaling.
pub const GLYPH: u32 = 8;

/// Width in pixels of `text` at `scale`.
pub fn text_width(text: &str, scale: u32) -> u32 {
    text.chars().count() as u32 * GLYPH * scale
}

/// Draws `text` with its top-left corner at `(x, y)`; characters outside printable ASCII show
/// as `?`, and pixels outside the image are skipped.
pub fn draw_text(
    image: &mut RgbImage,
    (x, y): (i64, i64),
    text: &str,
    scale: u32,
    colour: Rgb<u8>,
) {
    let scale = scale.max(1) as i64;
    let (w, h) = (image.width() as i64, image.height() as i64);
    for (k, ch) in text.chars().enumerate() {
        let code = if ch.is_ascii_graphic() || ch == ' ' {
            ch as usize
        } else {
            '?' as usize
        };
        let glyph = BASIC_LEGACY[code];
        let left = x + k as i64 * GLYPH as i64 * scale;
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..GLYPH as i64 {
                // The least significant bit is the leftmost pixel.
                if bits >> col & 1 == 0 {
                    continue;
                }
                for dy in 0..scale {
                    for dx in 0..scale {
                        let (px, py) = (left + col * scale + dx, y + row as i64 * scale + dy);
                        if (0..w).contains(&px) && (0..h).contains(&py) {
                            image.put_pixel(px as u32, py as u32, colour);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_glyph_pixels_inside_its_cell_only() {
        let mut img = RgbImage::from_pixel(40, 20, Rgb([255, 255, 255]));
        draw_text(&mut img, (2, 3), "1", 2, Rgb([0, 0, 0]));
        let dark: Vec<(u32, u32)> = img
            .enumerate_pixels()
            .filter(|(_, _, p)| p.0 == [0, 0, 0])
            .map(|(x, y, _)| (x, y))
            .collect();
        assert!(dark.len() > 20);
        assert!(dark
            .iter()
            .all(|&(x, y)| (2..18).contains(&x) && (3..19).contains(&y)));
        assert_eq!(text_width("0.5", 2), 48);
        // Off-image text and non-ASCII characters do not panic.
        draw_text(&mut img, (-30, 15), "é€x", 3, Rgb([0, 0, 0]));
    }
}

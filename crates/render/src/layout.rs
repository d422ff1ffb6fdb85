//! Where everything goes in a figure: a grid of views (one row per map, one column per view),
//! an optional title strip above each row, and one colour bar at the right for all rows.

use image::{Rgb, RgbImage};
use serde::Serialize;

use crate::text::{draw_text, text_width, GLYPH};
use crate::RenderParams;

/// A rectangle of pixels: columns `x..x + width`, rows `y..y + height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Rect {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

/// The geometry of a figure, so that callers (and tests) can find each view and the colour bar.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Layout {
    pub width: u32,
    pub height: u32,
    pub rows: u32,
    pub views: u32,
    /// Side of each square view.
    pub view_size: u32,
    /// Height of the title strip above each row (0 without titles).
    pub title_height: u32,
    /// Screen pixels per font pixel of the 8x8 labels: about one per 256 pixels of view.
    pub text_scale: u32,
    /// The colour bar's gradient: value 1 on its top row, 0 on its bottom row, `v` at height
    /// fraction `v` in between (before gamma, like its labels). `None` when it is turned off.
    pub colorbar: Option<Rect>,
    /// The caption under the bar (`gamma 0.5`) when gamma is not 1.
    pub caption: Option<String>,
}

/// Padding around the bar, in font pixels.
const PAD: u32 = 4;
const BAR_WIDTH: u32 = 12;
const TICK: u32 = 3;
const LABEL_GAP: u32 = 4;
/// Where the bar's labels go, as fractions of its height.
const TICKS: [f64; 3] = [1.0, 0.5, 0.0];

/// The bar's labels at [`TICKS`]: 1, 0.5 and 0, or the values of `range` there.
fn labels(range: Option<[f64; 2]>) -> [(f64, String); 3] {
    let [lo, hi] = range.unwrap_or([0.0, 1.0]);
    TICKS.map(|t| (t, short_number(lo + t * (hi - lo))))
}

/// `v` in at most four significant digits, as the colour bar labels it: `812`, `0.5`,
/// `0.00312`, `1.25e6`.
pub fn short_number(v: f64) -> String {
    let trim = |s: String| {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    };
    let a = v.abs();
    if a == 0.0 || !a.is_finite() {
        return if a == 0.0 { "0".into() } else { format!("{v}") };
    }
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        return trim(format!("{v:.decimals$}"));
    }
    let s = format!("{v:.3e}");
    match s.split_once('e') {
        Some((m, e)) => format!("{}e{e}", trim(m.to_string())),
        None => s,
    }
}

/// `gamma 0.5`, with at most three decimals.
fn caption(gamma: f64) -> Option<String> {
    if (gamma - 1.0).abs() < 1e-9 {
        return None;
    }
    let g = format!("{gamma:.3}");
    let g = g.trim_end_matches('0').trim_end_matches('.');
    Some(format!("gamma {g}"))
}

impl Layout {
    /// The layout of `rows` maps with `params`; `titled` reserves a title strip per row.
    pub fn new(params: &RenderParams, rows: u32, titled: bool) -> Layout {
        let size = params.size;
        let s = (size + 128) / 256;
        let s = s.max(1);
        let title_height = if titled { (GLYPH + 6) * s } else { 0 };
        let height = rows * (title_height + size);
        let grid_width = params.views * size;
        let caption = params.colorbar.then(|| caption(params.gamma)).flatten();
        let (colorbar, column) = if params.colorbar {
            let cs = (s / 2).max(1);
            let label_w = labels(params.bar_range)
                .iter()
                .map(|(_, l)| text_width(l, s))
                .max()
                .unwrap_or(0);
            let bar_column = (PAD + BAR_WIDTH + TICK + LABEL_GAP + PAD) * s + label_w;
            let caption_w = caption
                .as_deref()
                .map_or(0, |c| text_width(c, cs) + 2 * PAD * s);
            let column = bar_column.max(caption_w);
            let caption_h = if caption.is_some() {
                GLYPH * cs + PAD * s
            } else {
                0
            };
            let bar_h = ((0.7 * height as f64).round() as u32)
                .min((1.5 * size as f64).round() as u32)
                .max(2);
            let y = height.saturating_sub(bar_h + caption_h) / 2;
            (
                Some(Rect {
                    x: grid_width + PAD * s,
                    y,
                    width: BAR_WIDTH * s,
                    height: bar_h,
                }),
                column,
            )
        } else {
            (None, 0)
        };
        Layout {
            width: grid_width + column,
            height,
            rows,
            views: params.views,
            view_size: size,
            title_height,
            text_scale: s,
            colorbar,
            caption,
        }
    }

    /// Where view `view` of row `row` goes.
    pub fn view(&self, row: u32, view: u32) -> Rect {
        Rect {
            x: view * self.view_size,
            y: row * (self.title_height + self.view_size) + self.title_height,
            width: self.view_size,
            height: self.view_size,
        }
    }

    /// The title strip of row `row` (zero height without titles).
    pub fn title(&self, row: u32) -> Rect {
        Rect {
            x: 0,
            y: row * (self.title_height + self.view_size),
            width: self.views * self.view_size,
            height: self.title_height,
        }
    }
}

/// Black on light backgrounds, white on dark ones.
pub(crate) fn ink(background: [u8; 3]) -> Rgb<u8> {
    let [r, g, b] = background.map(f64::from);
    if 0.299 * r + 0.587 * g + 0.114 * b > 140.0 {
        Rgb([0, 0, 0])
    } else {
        Rgb([255, 255, 255])
    }
}

/// Writes `title` into row `row`'s title strip, left-aligned.
pub(crate) fn draw_title(
    image: &mut RgbImage,
    layout: &Layout,
    row: u32,
    title: &str,
    ink: Rgb<u8>,
) {
    let strip = layout.title(row);
    let s = layout.text_scale;
    let y = strip.y + strip.height.saturating_sub(GLYPH * s) / 2;
    draw_text(image, ((PAD * s) as i64, y as i64), title, s, ink);
}

/// Sets one pixel if it is inside the image.
fn put_pixel(image: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if (0..image.width() as i64).contains(&x) && (0..image.height() as i64).contains(&y) {
        image.put_pixel(x as u32, y as u32, c);
    }
}

/// Draws the colour bar of `layout`: the gradient, a frame, ticks and labels at 0, 0.5 and 1,
/// and the gamma caption.
pub(crate) fn draw_colorbar(image: &mut RgbImage, layout: &Layout, params: &RenderParams) {
    let Some(bar) = layout.colorbar else {
        return;
    };
    let ink = ink(params.background);
    let s = layout.text_scale;
    let h = bar.height.max(2);
    for i in 0..bar.height {
        let t = 1.0 - i as f64 / (h - 1) as f64;
        let c = Rgb(params.colormap.rgb8(t.powf(params.gamma)));
        for x in bar.x..bar.x + bar.width {
            image.put_pixel(x, bar.y + i, c);
        }
    }
    let put = |image: &mut RgbImage, x: i64, y: i64| put_pixel(image, x, y, ink);
    // A one-pixel frame just outside the gradient.
    let (x0, y0) = (bar.x as i64 - 1, bar.y as i64 - 1);
    let (x1, y1) = ((bar.x + bar.width) as i64, (bar.y + bar.height) as i64);
    for x in x0..=x1 {
        put(image, x, y0);
        put(image, x, y1);
    }
    for y in y0..=y1 {
        put(image, x0, y);
        put(image, x1, y);
    }
    let thick = (s / 2).max(1) as i64;
    let label_x = (bar.x + bar.width + (TICK + LABEL_GAP) * s) as i64;
    for (value, label) in labels(params.bar_range) {
        let y = bar.y as i64 + ((1.0 - value) * (h - 1) as f64).round() as i64;
        for dy in 0..thick {
            for x in x1..x1 + (TICK * s) as i64 {
                put(image, x, y - thick / 2 + dy);
            }
        }
        draw_text(image, (label_x, y - (GLYPH * s / 2) as i64), &label, s, ink);
    }
    if let Some(caption) = &layout.caption {
        let cs = (s / 2).max(1);
        let column_x = layout.views * layout.view_size;
        let column_w = layout.width - column_x;
        let w = text_width(caption, cs);
        let x = column_x as i64 + (column_w as i64 - w as i64).max(0) / 2;
        let y = (bar.y + bar.height + PAD * s) as i64;
        draw_text(image, (x, y), caption, cs, ink);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_titles_and_bar_do_not_overlap() {
        let p = RenderParams::default();
        let l = Layout::new(&p, 3, true);
        assert_eq!(l.text_scale, 2);
        assert_eq!(l.height, 3 * (512 + l.title_height));
        let bar = l.colorbar.unwrap();
        assert!(bar.x >= 4 * 512 && bar.x + bar.width < l.width);
        assert!(bar.y + bar.height <= l.height);
        assert_eq!(l.view(2, 3).x, 3 * 512);
        assert_eq!(l.view(1, 0).y, 512 + 2 * l.title_height);
        assert_eq!(l.title(1).y + l.title_height, l.view(1, 0).y);
        assert_eq!(l.caption.as_deref(), Some("gamma 0.5"));
    }

    #[test]
    fn caption_only_when_gamma_is_not_one_and_bar_can_be_off() {
        assert_eq!(caption(1.0), None);
        assert_eq!(caption(2.0).as_deref(), Some("gamma 2"));
        assert_eq!(caption(0.3333333).as_deref(), Some("gamma 0.333"));
        let p = RenderParams {
            colorbar: false,
            ..RenderParams::default()
        };
        let l = Layout::new(&p, 1, false);
        assert_eq!((l.width, l.height), (4 * 512, 512));
        assert_eq!(l.colorbar, None);
    }

    #[test]
    fn bar_labels_show_the_range_in_four_digits() {
        let texts = |r| labels(r).map(|(_, l)| l);
        assert_eq!(texts(None), ["1", "0.5", "0"]);
        assert_eq!(texts(Some([0.0, 812.0])), ["812", "406", "0"]);
        assert_eq!(texts(Some([-0.5, 0.25])), ["0.25", "-0.125", "-0.5"]);
        assert_eq!(short_number(0.003125), "0.003125");
        assert_eq!(short_number(0.0031256), "0.003126");
        assert_eq!(short_number(1_250_000.0), "1.25e6");
        assert_eq!(short_number(2.5e-5), "2.5e-5");
        assert_eq!(short_number(12345.6), "12346");
        // Wider labels widen the bar's column.
        let p = RenderParams::default();
        let wide = RenderParams {
            bar_range: Some([0.0, 1.25e6]),
            ..p.clone()
        };
        assert!(Layout::new(&wide, 1, false).width > Layout::new(&p, 1, false).width);
    }

    #[test]
    fn ink_contrasts_with_the_background() {
        assert_eq!(ink([255, 255, 255]), Rgb([0, 0, 0]));
        assert_eq!(ink([0, 0, 0]), Rgb([255, 255, 255]));
    }
}

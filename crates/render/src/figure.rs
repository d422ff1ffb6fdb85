//! Figures drawn as a list of shapes (rectangles, polylines, labels) and written by two small
//! back ends: SVG text, and an anti-aliased raster for PNG whose labels use this crate's bitmap
//! font. The rater report's score plot and the studies' training curves are such figures.

use crate::{draw_text, text_width};
use image::{Rgb, RgbImage};

/// Black, for axes and labels.
pub const BLACK: Colour = [0, 0, 0];

/// An RGB colour.
pub type Colour = [u8; 3];

/// Horizontal placement of a label relative to its anchor point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

/// One thing drawn, in pixels from the top-left corner.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Rect {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        fill: Colour,
        stroke: Option<Colour>,
    },
    Line {
        points: Vec<(f64, f64)>,
        colour: Colour,
        width: f64,
        dashed: bool,
    },
    /// A label whose top edge is at `y`; `scale` multiplies the 8-pixel glyphs.
    Text {
        x: f64,
        y: f64,
        text: String,
        scale: u32,
        anchor: Anchor,
        colour: Colour,
    },
}

/// A figure of `width` x `height` pixels on white.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    pub width: u32,
    pub height: u32,
    pub shapes: Vec<Shape>,
}

/// Dash and gap lengths of dashed lines, in pixels.
pub const DASH: (f64, f64) = (8.0, 5.0);

/// A "nice" tick step (1, 2 or 5 times a power of ten) for about `ticks` ticks over `span`.
pub fn nice_step(span: f64, ticks: f64) -> f64 {
    let raw = (span / ticks).max(1e-12);
    let p = 10f64.powf(raw.log10().floor());
    let f = raw / p;
    p * if f <= 1.0 {
        1.0
    } else if f <= 2.0 {
        2.0
    } else if f <= 5.0 {
        5.0
    } else {
        10.0
    }
}

/// `v` with as many decimals as `step` needs.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

fn hex([r, g, b]: Colour) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// `text` with `&`, `<`, `>` and `"` escaped for XML.
pub fn xml_escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

impl Figure {
    /// The figure as a standalone SVG document.
    pub fn svg(&self) -> String {
        let mut out = format!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\">\n<rect x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n",
            w = self.width,
            h = self.height
        );
        for shape in &self.shapes {
            out += &match shape {
                Shape::Rect { x, y, w, h, fill, stroke } => format!(
                    "<rect x=\"{x:.2}\" y=\"{y:.2}\" width=\"{w:.2}\" height=\"{h:.2}\" fill=\"{}\"{}/>\n",
                    hex(*fill),
                    stroke.map_or(String::new(), |c| format!(" stroke=\"{}\"", hex(c)))
                ),
                Shape::Line { points, colour, width, dashed } => format!(
                    "<polyline points=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"{width}\"{}/>\n",
                    points.iter().map(|(x, y)| format!("{x:.2},{y:.2}")).collect::<Vec<_>>().join(" "),
                    hex(*colour),
                    if *dashed { format!(" stroke-dasharray=\"{} {}\"", DASH.0, DASH.1) } else { String::new() }
                ),
                Shape::Text { x, y, text, scale, anchor, colour } => format!(
                    "<text x=\"{x:.2}\" y=\"{:.2}\" font-family=\"monospace\" font-size=\"{}\" text-anchor=\"{}\" fill=\"{}\">{}</text>\n",
                    y + 6.5 * f64::from(*scale),
                    8 * scale + 2,
                    match anchor {
                        Anchor::Start => "start",
                        Anchor::Middle => "middle",
                        Anchor::End => "end",
                    },
                    hex(*colour),
                    xml_escape(text)
                ),
            };
        }
        out + "</svg>\n"
    }

    /// The figure as an RGB image: filled rectangles, anti-aliased lines (coverage from the
    /// distance to each segment) and bitmap-font labels.
    pub fn raster(&self) -> RgbImage {
        let mut img = RgbImage::from_pixel(self.width, self.height, Rgb([255, 255, 255]));
        for shape in &self.shapes {
            match shape {
                Shape::Rect {
                    x,
                    y,
                    w,
                    h,
                    fill,
                    stroke,
                } => {
                    fill_rect(&mut img, (*x, *y, *w, *h), *fill);
                    if let Some(c) = stroke {
                        let corners =
                            [(*x, *y), (x + w, *y), (x + w, y + h), (*x, y + h), (*x, *y)];
                        for seg in corners.windows(2) {
                            segment(&mut img, seg[0], seg[1], *c, 1.0, false);
                        }
                    }
                }
                Shape::Line {
                    points,
                    colour,
                    width,
                    dashed,
                } => {
                    for seg in points.windows(2) {
                        segment(&mut img, seg[0], seg[1], *colour, *width, *dashed);
                    }
                }
                Shape::Text {
                    x,
                    y,
                    text,
                    scale,
                    anchor,
                    colour,
                } => {
                    let w = f64::from(text_width(text, *scale));
                    let x0 = match anchor {
                        Anchor::Start => *x,
                        Anchor::Middle => x - w / 2.0,
                        Anchor::End => x - w,
                    };
                    draw_text(
                        &mut img,
                        (x0.round() as i64, y.round() as i64),
                        text,
                        *scale,
                        Rgb(*colour),
                    );
                }
            }
        }
        img
    }
}

/// Blends `colour` into pixel (x, y) with weight `alpha`; pixels outside are skipped.
fn blend(img: &mut RgbImage, x: i64, y: i64, colour: Colour, alpha: f64) {
    if x < 0 || y < 0 || x >= i64::from(img.width()) || y >= i64::from(img.height()) {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    for (c, &target) in p.0.iter_mut().zip(&colour) {
        *c = (f64::from(*c) * (1.0 - alpha) + f64::from(target) * alpha).round() as u8;
    }
}

fn fill_rect(img: &mut RgbImage, (x, y, w, h): (f64, f64, f64, f64), colour: Colour) {
    for py in y.round() as i64..(y + h).round() as i64 {
        for px in x.round() as i64..(x + w).round() as i64 {
            blend(img, px, py, colour, 1.0);
        }
    }
}

/// A segment of `width` pixels from `a` to `b`; pixel centres within half the width get full
/// colour, fading out over one pixel beyond. Dashed segments skip the gaps, measured along it.
fn segment(
    img: &mut RgbImage,
    a: (f64, f64),
    b: (f64, f64),
    colour: Colour,
    width: f64,
    dashed: bool,
) {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let len = len2.sqrt();
    let r = width / 2.0 + 1.0;
    let (x0, x1) = (
        (a.0.min(b.0) - r).floor() as i64,
        (a.0.max(b.0) + r).ceil() as i64,
    );
    let (y0, y1) = (
        (a.1.min(b.1) - r).floor() as i64,
        (a.1.max(b.1) + r).ceil() as i64,
    );
    for py in y0..=y1 {
        for px in x0..=x1 {
            let (cx, cy) = (px as f64 + 0.5, py as f64 + 0.5);
            let t = if len2 > 0.0 {
                (((cx - a.0) * dx + (cy - a.1) * dy) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            if dashed && (t * len) % (DASH.0 + DASH.1) > DASH.0 {
                continue;
            }
            let d = ((cx - a.0 - t * dx).powi(2) + (cy - a.1 - t * dy).powi(2)).sqrt();
            let alpha = (width / 2.0 + 0.5 - d).clamp(0.0, 1.0);
            if alpha > 0.0 {
                blend(img, px, py, colour, alpha);
            }
        }
    }
}

/// One named line of a [`line_chart`].
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    pub label: String,
    pub colour: Colour,
    pub points: Vec<(f64, f64)>,
}

/// A line chart of `series` with ticked axes, a title and a legend of the labelled series
/// (non-finite points are skipped): the studies' training curves.
pub fn line_chart(title: &str, x_label: &str, y_label: &str, series: &[Series]) -> Figure {
    let (width, height) = (900u32, 560u32);
    let (left, right, top, bottom) = (90.0, 640.0, 60.0, 480.0);
    let finite = |&&(x, y): &&(f64, f64)| x.is_finite() && y.is_finite();
    let all: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().filter(finite).copied())
        .collect();
    let range = |v: &mut dyn Iterator<Item = f64>| {
        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        if lo.is_finite() && hi > lo {
            (lo, hi)
        } else if lo.is_finite() {
            (lo - 0.5, lo + 0.5)
        } else {
            (0.0, 1.0)
        }
    };
    let (x0, x1) = range(&mut all.iter().map(|p| p.0));
    let (y0, y1) = range(&mut all.iter().map(|p| p.1));
    let px = |x: f64| left + (x - x0) / (x1 - x0) * (right - left);
    let py = |y: f64| bottom - (y - y0) / (y1 - y0) * (bottom - top);
    let text = |x: f64, y: f64, text: String, anchor: Anchor| Shape::Text {
        x,
        y,
        text,
        scale: 2,
        anchor,
        colour: BLACK,
    };
    let mut shapes = vec![text(left, 8.0, title.to_string(), Anchor::Start)];
    let axis = |points| Shape::Line {
        points,
        colour: BLACK,
        width: 1.0,
        dashed: false,
    };
    shapes.push(axis(vec![(left, top), (left, bottom), (right, bottom)]));
    for (lo, hi, vertical) in [(x0, x1, false), (y0, y1, true)] {
        let step = nice_step(hi - lo, 6.0);
        let mut v = (lo / step).ceil() * step;
        while v <= hi + 1e-9 * step {
            let label = tick_label(v, step);
            if vertical {
                shapes.push(axis(vec![(left - 5.0, py(v)), (left, py(v))]));
                shapes.push(text(left - 8.0, py(v) - 8.0, label, Anchor::End));
            } else {
                shapes.push(axis(vec![(px(v), bottom), (px(v), bottom + 5.0)]));
                shapes.push(text(px(v), bottom + 10.0, label, Anchor::Middle));
            }
            v += step;
        }
    }
    shapes.push(text(
        (left + right) / 2.0,
        bottom + 40.0,
        x_label.into(),
        Anchor::Middle,
    ));
    shapes.push(text(left, top - 26.0, y_label.into(), Anchor::Start));
    let mut legend = 0;
    for s in series {
        let points: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(finite)
            .map(|&(x, y)| (px(x), py(y)))
            .collect();
        shapes.push(Shape::Line {
            points,
            colour: s.colour,
            width: 2.0,
            dashed: false,
        });
        if s.label.is_empty() {
            continue;
        }
        let ly = top + 24.0 * legend as f64;
        legend += 1;
        shapes.push(Shape::Line {
            points: vec![(right + 20.0, ly + 8.0), (right + 50.0, ly + 8.0)],
            colour: s.colour,
            width: 3.0,
            dashed: false,
        });
        shapes.push(Shape::Text {
            x: right + 58.0,
            y: ly,
            text: s.label.clone(),
            scale: 1,
            anchor: Anchor::Start,
            colour: BLACK,
        });
    }
    Figure {
        width,
        height,
        shapes,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_and_labels() {
        assert_eq!(nice_step(1.0, 5.0), 0.2);
        assert_eq!(nice_step(3.3, 5.0), 1.0);
        assert_eq!(nice_step(0.07, 5.0), 0.02);
        assert_eq!(tick_label(-0.0, 0.5), "0.0");
        assert_eq!(tick_label(-1.0, 0.5), "-1.0");
        assert_eq!(tick_label(0.4, 0.2), "0.4");
        assert_eq!(tick_label(2.0, 1.0), "2");
    }

    #[test]
    fn both_back_ends_draw_the_same_shapes() {
        let fig = Figure {
            width: 40,
            height: 20,
            shapes: vec![
                Shape::Rect {
                    x: 2.0,
                    y: 2.0,
                    w: 10.0,
                    h: 6.0,
                    fill: [255, 0, 0],
                    stroke: None,
                },
                Shape::Line {
                    points: vec![(20.0, 10.5), (38.0, 10.5)],
                    colour: [0, 0, 255],
                    width: 1.0,
                    dashed: false,
                },
                Shape::Text {
                    x: 0.0,
                    y: 12.0,
                    text: "a<b".into(),
                    scale: 1,
                    anchor: Anchor::Start,
                    colour: BLACK,
                },
            ],
        };
        let img = fig.raster();
        assert_eq!(img.get_pixel(5, 5).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(30, 10).0, [0, 0, 255]);
        assert_eq!(img.get_pixel(30, 5).0, [255, 255, 255]);
        assert!(img
            .enumerate_pixels()
            .any(|(x, y, p)| y >= 12 && x < 24 && p.0 == [0, 0, 0]));
        let svg = fig.svg();
        assert!(svg.contains(
            "<rect x=\"2.00\" y=\"2.00\" width=\"10.00\" height=\"6.00\" fill=\"#ff0000\"/>"
        ));
        assert!(svg.contains("points=\"20.00,10.50 38.00,10.50\""));
        assert!(svg.contains(">a&lt;b</text>"));
        assert!(svg.trim_end().ends_with("</svg>"));
    }

    /// A rising series is drawn from the bottom-left towards the top-right of the plot area.
    #[test]
    fn a_line_chart_puts_its_points_on_the_axes() {
        let s = Series {
            label: "a".into(),
            colour: [200, 0, 0],
            points: vec![(0.0, 0.0), (f64::NAN, 1.0), (10.0, 1.0)],
        };
        let fig = line_chart("t", "x", "y", std::slice::from_ref(&s));
        let line = fig
            .shapes
            .iter()
            .find_map(|sh| match sh {
                Shape::Line { points, colour, .. }
                    if *colour == s.colour && points.len() == 2 && points[0].0 < 600.0 =>
                {
                    Some(points.clone())
                }
                _ => None,
            })
            .expect("the series' line");
        assert_eq!(line, vec![(90.0, 480.0), (640.0, 60.0)]);
        // The line's middle pixel is drawn in the series' colour (anti-aliased: mostly).
        let [r, g, b] = fig.raster().get_pixel(365, 270).0;
        assert!(r > 195 && g < 80 && b < 80, "{r} {g} {b}");
    }
}

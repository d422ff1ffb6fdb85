//! The score figure: a histogram of the polarity-corrected scores with the Gaussian KDE over
//! it, the line of subjective equality at 0 and the report's interval shaded. It is built once
//! as a list of shapes and written by two small back ends: SVG text, and an anti-aliased
//! raster for PNG with labels drawn by meshgaze-render's text drawer (its 8x8 bitmap font),
//! so the report's figure and the render figures share one font and one drawer.

use meshgaze_render::{draw_text, text_width, Rgb, RgbImage};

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
const DASH: (f64, f64) = (8.0, 5.0);

const BLACK: Colour = [0, 0, 0];
const GREY: Colour = [110, 110, 110];
const BAR: Colour = [176, 200, 232];
const BAR_EDGE: Colour = [78, 110, 160];
const KDE: Colour = [200, 40, 30];
const BAND: Colour = [255, 238, 190];

/// What the score figure shows.
#[derive(Debug, Clone)]
pub struct ScorePlot<'a> {
    /// Methods A (positive scores) and B.
    pub methods: &'a [String; 2],
    /// Histogram counts over equal bins of [-1, 1].
    pub counts: &'a [usize],
    /// The KDE as (x, density) from -1 to 1.
    pub kde: &'a [(f64, f64)],
    pub bandwidth: f64,
    pub interval: [f64; 2],
    pub share_interval: f64,
    pub answers: usize,
    pub raters: usize,
}

/// A "nice" tick step (1, 2 or 5 times a power of ten) for about `ticks` ticks over `span`.
fn nice_step(span: f64, ticks: f64) -> f64 {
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
fn tick_label(v: f64, step: f64) -> String {
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let s = format!("{v:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

impl ScorePlot<'_> {
    /// Lays the figure out: title, shaded interval, bars (as densities, so they share the KDE's
    /// axis), the KDE, the equality line, axes with ticks, labels and a legend.
    pub fn figure(&self) -> Figure {
        let (width, height) = (960u32, 600u32);
        let (left, right, top, bottom) = (90.0, 930.0, 84.0, 500.0);
        let bins = self.counts.len().max(1);
        let bin_width = 2.0 / bins as f64;
        let n = self.answers.max(1) as f64;
        let bar_density: Vec<f64> = self
            .counts
            .iter()
            .map(|&c| c as f64 / (n * bin_width))
            .collect();
        let peak = bar_density
            .iter()
            .copied()
            .chain(self.kde.iter().map(|p| p.1))
            .fold(0.0f64, f64::max)
            .max(0.1);
        // Headroom of 40% above the highest bar or curve keeps the legend clear of the data.
        let y_step = nice_step(peak * 1.4, 7.0);
        let y_max = (peak * 1.4 / y_step).ceil() * y_step;
        let px = |x: f64| left + (x + 1.0) / 2.0 * (right - left);
        let py = |y: f64| bottom - y / y_max * (bottom - top);
        let mut s = Vec::new();
        let text = |x, y, t: String, scale, anchor| Shape::Text {
            x,
            y,
            text: t,
            scale,
            anchor,
            colour: BLACK,
        };
        let [a, b] = self.methods;
        s.push(text(
            f64::from(width) / 2.0,
            16.0,
            format!(
                "{a} vs {b}: {} answers, {} raters",
                self.answers, self.raters
            ),
            2,
            Anchor::Middle,
        ));
        let [lo, hi] = self.interval;
        s.push(Shape::Rect {
            x: px(lo),
            y: top,
            w: px(hi) - px(lo),
            h: bottom - top,
            fill: BAND,
            stroke: None,
        });
        for (i, d) in bar_density.iter().enumerate() {
            let x0 = -1.0 + i as f64 * bin_width;
            if *d > 0.0 {
                s.push(Shape::Rect {
                    x: px(x0),
                    y: py(*d),
                    w: px(x0 + bin_width) - px(x0),
                    h: bottom - py(*d),
                    fill: BAR,
                    stroke: Some(BAR_EDGE),
                });
            }
        }
        let line = |points, colour, width, dashed| Shape::Line {
            points,
            colour,
            width,
            dashed,
        };
        s.push(line(
            self.kde.iter().map(|&(x, y)| (px(x), py(y))).collect(),
            KDE,
            2.5,
            false,
        ));
        s.push(line(
            vec![(px(0.0), top), (px(0.0), bottom)],
            BLACK,
            1.5,
            true,
        ));
        // Axes, ticks and tick labels.
        s.push(line(
            vec![(left, top), (left, bottom), (right, bottom)],
            BLACK,
            1.5,
            false,
        ));
        for k in 0..=8 {
            let x = -1.0 + 0.25 * f64::from(k);
            let long = k % 2 == 0;
            s.push(line(
                vec![
                    (px(x), bottom),
                    (px(x), bottom + if long { 8.0 } else { 4.0 }),
                ],
                BLACK,
                1.0,
                false,
            ));
            if long {
                s.push(text(
                    px(x),
                    bottom + 14.0,
                    tick_label(x, 0.5),
                    2,
                    Anchor::Middle,
                ));
            }
        }
        let mut y = 0.0;
        while y <= y_max + 1e-9 {
            s.push(line(
                vec![(left - 8.0, py(y)), (left, py(y))],
                BLACK,
                1.0,
                false,
            ));
            s.push(text(
                left - 12.0,
                py(y) - 8.0,
                tick_label(y, y_step),
                2,
                Anchor::End,
            ));
            y += y_step;
        }
        s.push(text(left, top - 26.0, "density".into(), 2, Anchor::Start));
        s.push(text(
            px(0.0),
            bottom + 40.0,
            "polarity-corrected score".into(),
            2,
            Anchor::Middle,
        ));
        s.push(text(
            left,
            bottom + 66.0,
            format!("<- {b} better"),
            2,
            Anchor::Start,
        ));
        s.push(text(
            right,
            bottom + 66.0,
            format!("{a} better ->"),
            2,
            Anchor::End,
        ));
        // Legend, top left, in the headroom.
        let (lx, ly) = (left + 16.0, top + 12.0);
        let entries: [(Shape, String); 4] = [
            (
                Shape::Rect {
                    x: lx,
                    y: ly,
                    w: 24.0,
                    h: 14.0,
                    fill: BAR,
                    stroke: Some(BAR_EDGE),
                },
                "histogram".into(),
            ),
            (
                line(
                    vec![(lx, ly + 30.0), (lx + 24.0, ly + 30.0)],
                    KDE,
                    2.5,
                    false,
                ),
                format!("Gaussian KDE, h = {:.3}", self.bandwidth),
            ),
            (
                line(
                    vec![(lx, ly + 52.0), (lx + 24.0, ly + 52.0)],
                    BLACK,
                    1.5,
                    true,
                ),
                "subjective equality (0)".into(),
            ),
            (
                Shape::Rect {
                    x: lx,
                    y: ly + 66.0,
                    w: 24.0,
                    h: 14.0,
                    fill: BAND,
                    stroke: Some(GREY),
                },
                format!(
                    "share in [{lo:.2}, {hi:.2}]: {:.1}%",
                    100.0 * self.share_interval
                ),
            ),
        ];
        let longest = entries
            .iter()
            .map(|e| e.1.chars().count())
            .max()
            .unwrap_or(0);
        s.push(Shape::Rect {
            x: lx - 10.0,
            y: ly - 10.0,
            w: 54.0 + 16.0 * longest as f64,
            h: 22.0 * entries.len() as f64 + 14.0,
            fill: [255, 255, 255],
            stroke: Some(GREY),
        });
        for (k, (mark, label)) in entries.into_iter().enumerate() {
            s.push(mark);
            s.push(Shape::Text {
                x: lx + 34.0,
                y: ly + 22.0 * k as f64 - 1.0,
                text: label,
                scale: 2,
                anchor: Anchor::Start,
                colour: GREY,
            });
        }
        Figure {
            width,
            height,
            shapes: s,
        }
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
}

//! The score figure: a histogram of the polarity-corrected scores with the Gaussian KDE over
//! it, the line of subjective equality at 0 and the report's interval shaded, as a
//! [`meshgaze_render::figure::Figure`] (SVG and PNG from one list of shapes).

use meshgaze_render::figure::{nice_step, tick_label, BLACK};
pub use meshgaze_render::figure::{xml_escape, Anchor, Colour, Figure, Shape};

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

//! Colormaps for display: jet (what most mesh-saliency papers show), turbo, viridis, gray.

use serde::{Deserialize, Serialize};

/// A colormap from [0, 1] to RGB.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Colormap {
    #[default]
    Jet,
    Turbo,
    Viridis,
    Gray,
}

/// Piecewise-linear interpolation in a table of evenly spaced RGB stops.
fn lerp_table(table: &[[f64; 3]], x: f64) -> [f64; 3] {
    let x = x.clamp(0.0, 1.0) * (table.len() - 1) as f64;
    let i = (x.floor() as usize).min(table.len() - 2);
    let f = x - i as f64;
    let (a, b) = (table[i], table[i + 1]);
    [
        a[0] + (b[0] - a[0]) * f,
        a[1] + (b[1] - a[1]) * f,
        a[2] + (b[2] - a[2]) * f,
    ]
}

impl Colormap {
    /// RGB in [0, 1] for `x` in [0, 1] (clamped; NaN maps to 0).
    pub fn rgb(self, x: f64) -> [f64; 3] {
        let x = if x.is_nan() { 0.0 } else { x.clamp(0.0, 1.0) };
        match self {
            // MATLAB's jet: dark blue, blue, cyan, yellow, red, dark red.
            Colormap::Jet => {
                let r = (1.5 - (4.0 * x - 3.0).abs()).clamp(0.0, 1.0);
                let g = (1.5 - (4.0 * x - 2.0).abs()).clamp(0.0, 1.0);
                let b = (1.5 - (4.0 * x - 1.0).abs()).clamp(0.0, 1.0);
                [r, g, b]
            }
            // Google's Turbo, polynomial fit by its author (Mikhailov, 2019).
            Colormap::Turbo => {
                let r = 0.13572138
                    + x * (4.61539260
                        + x * (-42.66032258
                            + x * (132.13108234 + x * (-152.94239396 + x * 59.28637943))));
                let g = 0.09140261
                    + x * (2.19418839
                        + x * (4.84296658
                            + x * (-14.18503333 + x * (4.27729857 + x * 2.82956604))));
                let b = 0.10667330
                    + x * (12.64194608
                        + x * (-60.58204836
                            + x * (110.36276771 + x * (-89.90310912 + x * 27.34824973))));
                [r.clamp(0.0, 1.0), g.clamp(0.0, 1.0), b.clamp(0.0, 1.0)]
            }
            Colormap::Viridis => lerp_table(
                &[
                    [0.267, 0.005, 0.329],
                    [0.283, 0.141, 0.458],
                    [0.254, 0.265, 0.530],
                    [0.207, 0.372, 0.553],
                    [0.164, 0.471, 0.558],
                    [0.128, 0.567, 0.551],
                    [0.135, 0.659, 0.518],
                    [0.267, 0.749, 0.441],
                    [0.478, 0.821, 0.3185],
                    [0.741, 0.873, 0.150],
                    [0.993, 0.906, 0.144],
                ],
                x,
            ),
            Colormap::Gray => [x, x, x],
        }
    }

    /// RGB bytes for `x` in [0, 1].
    pub fn rgb8(self, x: f64) -> [u8; 3] {
        let [r, g, b] = self.rgb(x);
        [
            (r * 255.0).round() as u8,
            (g * 255.0).round() as u8,
            (b * 255.0).round() as u8,
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jet_and_turbo_endpoints() {
        assert_eq!(Colormap::Jet.rgb8(0.0), [0, 0, 128]);
        assert_eq!(Colormap::Jet.rgb8(0.5), [128, 255, 128]);
        assert_eq!(Colormap::Jet.rgb8(1.0), [128, 0, 0]);
        // Turbo is blue in its first tenth and ends dark red.
        let [r, g, b] = Colormap::Turbo.rgb8(0.1);
        assert!(b > r && b > g);
        let [r, g, b] = Colormap::Turbo.rgb8(1.0);
        assert!(r > g && r > b);
        assert_eq!(Colormap::Gray.rgb8(f64::NAN), [0, 0, 0]);
        assert_eq!(Colormap::Viridis.rgb8(2.0), Colormap::Viridis.rgb8(1.0));
    }
}

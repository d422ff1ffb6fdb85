//! What a figure looks like: views, size, camera, background, anti-aliasing and colour.

use meshgaze_gaze::UpAxis;
use meshgaze_map::{Colormap, MapParams};
use serde::{Deserialize, Serialize};

use crate::RenderError;

/// Render parameters. The colour of a value `v` in [0, 1] is `colormap(v ^ gamma)`, exactly as
/// in the map stage's PLY colours ([`MapParams`]), so a figure and a `saliency.ply` agree.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RenderParams {
    /// Views per map, evenly spaced around the up axis (4: front, right, back, left).
    pub views: u32,
    /// Side of each (square) view in pixels (512).
    pub size: u32,
    /// Camera height above the equator, degrees (20).
    pub elevation_deg: f32,
    /// Azimuth of the first view, degrees from the front, right-handed about the up axis (0).
    pub azimuth_deg: f32,
    /// Full field of view of the perspective camera, degrees (30).
    pub fov_deg: f32,
    /// The mesh's up axis: views turn about it and it points up in the image (y).
    pub up: UpAxis,
    /// Background RGB (white).
    pub background: [u8; 3],
    /// Samples per pixel along each side: 2 renders at 2x2 the size and averages (2; 1 = off).
    pub supersample: u32,
    pub colormap: Colormap,
    /// Display gamma (0.5).
    pub gamma: f64,
    /// Draw the colour bar (true).
    pub colorbar: bool,
    /// The data values the colour bar's ends stand for, `[bottom, top]`, when the maps were
    /// normalized for display; its labels show them. `None`: the maps are in [0, 1] as given.
    pub bar_range: Option<[f64; 2]>,
}

impl Default for RenderParams {
    fn default() -> Self {
        let map = MapParams::default();
        RenderParams {
            views: 4,
            size: 512,
            elevation_deg: 20.0,
            azimuth_deg: 0.0,
            fov_deg: 30.0,
            up: UpAxis::Y,
            background: [255, 255, 255],
            supersample: 2,
            colormap: map.colormap,
            gamma: map.gamma,
            colorbar: true,
            bar_range: None,
        }
    }
}

impl RenderParams {
    /// These parameters with the colormap and gamma of `map`, so that figures match the map
    /// stage's colours.
    pub fn with_map(mut self, map: &MapParams) -> Self {
        self.colormap = map.colormap;
        self.gamma = map.gamma;
        self
    }

    /// Checks ranges; the message names the parameter.
    pub fn check(&self) -> Result<(), RenderError> {
        let bad = |m: String| Err(RenderError::Params(m));
        if !(1..=64).contains(&self.views) {
            return bad(format!("views must be in 1..=64, got {}", self.views));
        }
        if !(32..=4096).contains(&self.size) {
            return bad(format!(
                "size must be in 32..=4096 pixels, got {}",
                self.size
            ));
        }
        if !(1..=4).contains(&self.supersample) {
            return bad(format!(
                "supersample must be in 1..=4, got {}",
                self.supersample
            ));
        }
        if self.size * self.supersample > 8192 {
            return bad(format!(
                "size x supersample must be at most 8192 samples across, got {} x {}",
                self.size, self.supersample
            ));
        }
        if !(self.elevation_deg.is_finite() && self.elevation_deg.abs() <= 89.0) {
            return bad(format!(
                "elevation_deg must be in [-89, 89], got {}",
                self.elevation_deg
            ));
        }
        if !self.azimuth_deg.is_finite() {
            return bad(format!(
                "azimuth_deg must be finite, got {}",
                self.azimuth_deg
            ));
        }
        if !(self.fov_deg.is_finite() && (1.0..=120.0).contains(&self.fov_deg)) {
            return bad(format!("fov_deg must be in [1, 120], got {}", self.fov_deg));
        }
        if !(self.gamma.is_finite() && self.gamma > 0.0) {
            return bad(format!("gamma must be > 0, got {}", self.gamma));
        }
        Ok(())
    }

    /// Azimuth of view `k`, degrees.
    pub fn azimuth_of(&self, k: u32) -> f32 {
        self.azimuth_deg + 360.0 * k as f32 / self.views.max(1) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_check_and_bad_values_are_named() {
        let p = RenderParams::default();
        assert!(p.check().is_ok());
        assert_eq!((p.views, p.size, p.supersample), (4, 512, 2));
        assert_eq!(p.colormap, Colormap::Jet);
        assert_eq!(p.gamma, 0.5);
        for (q, name) in [
            (
                RenderParams {
                    views: 0,
                    ..p.clone()
                },
                "views",
            ),
            (
                RenderParams {
                    gamma: -1.0,
                    ..p.clone()
                },
                "gamma",
            ),
            (
                RenderParams {
                    elevation_deg: 90.0,
                    ..p.clone()
                },
                "elevation",
            ),
            (
                RenderParams {
                    supersample: 9,
                    ..p.clone()
                },
                "supersample",
            ),
        ] {
            let e = q.check().unwrap_err().to_string();
            assert!(e.contains(name), "{e}");
        }
        assert_eq!(p.azimuth_of(1), 90.0);
    }

    #[test]
    fn serde_round_trip_with_defaults_filled_in() {
        let p: RenderParams =
            serde_json::from_str(r#"{"views": 2, "up": "z", "colormap": "turbo"}"#).unwrap();
        assert_eq!(p.views, 2);
        assert_eq!(p.up, UpAxis::Z);
        assert_eq!(p.colormap, Colormap::Turbo);
        assert_eq!(p.size, 512);
        let back: RenderParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        assert!(serde_json::from_str::<RenderParams>(r#"{"view": 2}"#).is_err());
        let m = MapParams {
            gamma: 1.0,
            colormap: Colormap::Gray,
            ..MapParams::default()
        };
        let q = RenderParams::default().with_map(&m);
        assert_eq!((q.gamma, q.colormap), (1.0, Colormap::Gray));
    }
}

//! `meshgaze render`: PNG figures of saliency maps, one row of shaded views per map with a
//! shared colour bar.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Result};
use meshgaze_render::files::render_files;
use meshgaze_render::{save_png, Colormap, RenderParams, UpAxis};

use crate::args::{secs, ColormapArg, MeshArgs, UpAxisArg};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// A map (.npy of any numeric type, or text with one value per line): one value per vertex
    /// (`vertex_saliency.npy`) or per face (`face_saliency.npy`, raw `face_hits.npy`). Maps
    /// outside [0, 1] are scaled for display (by their maximum, or min to max with negative
    /// values) and the colour bar shows their true range. Repeat for one row per map.
    #[arg(long = "map", value_name = "NPY", required = true)]
    maps: Vec<PathBuf>,
    /// Title of each row, in the order of `--map` (one per map). Without titles a single map
    /// gets no title strip and several maps are titled `<folder>/<file stem>` (just the stems
    /// or folders when those alone tell them apart), with the pipeline of a `summary.json`
    /// beside the map.
    #[arg(long = "title")]
    titles: Vec<String>,
    /// Views per map, evenly spaced around the up axis.
    #[arg(long, default_value_t = 4)]
    views: u32,
    /// Side of each view in pixels.
    #[arg(long, default_value_t = 512)]
    size: u32,
    /// Camera elevation above the equator, degrees.
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    elevation: f32,
    /// Azimuth of the first view, degrees (counter-clockwise seen from above).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    azimuth: f32,
    /// The mesh's up axis [default: y].
    #[arg(long, value_enum)]
    up: Option<UpAxisArg>,
    /// Colormap [default: jet].
    #[arg(long, value_enum)]
    colormap: Option<ColormapArg>,
    /// Display gamma: colours show value ^ gamma [default: 0.5].
    #[arg(long)]
    gamma: Option<f64>,
    /// Samples per pixel along each side (1 = no anti-aliasing).
    #[arg(long, default_value_t = 2)]
    supersample: u32,
    /// Background colour as RRGGBB hex.
    #[arg(long, default_value = "ffffff", value_parser = parse_hex_colour)]
    background: [u8; 3],
    /// Leave out the colour bar.
    #[arg(long)]
    no_colorbar: bool,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
}

/// `RRGGBB` (an optional leading `#`) to RGB.
fn parse_hex_colour(s: &str) -> Result<[u8; 3], String> {
    let h = s.strip_prefix('#').unwrap_or(s);
    if h.len() != 6 || !h.chars().all(|c| c.is_ascii_hexdigit()) {
        return Err(format!("expected RRGGBB hex, got {s:?}"));
    }
    let byte = |i: usize| u8::from_str_radix(&h[i..i + 2], 16).map_err(|e| e.to_string());
    Ok([byte(0)?, byte(2)?, byte(4)?])
}

impl Args {
    fn params(&self) -> RenderParams {
        let d = RenderParams::default();
        RenderParams {
            views: self.views,
            size: self.size,
            elevation_deg: self.elevation,
            azimuth_deg: self.azimuth,
            up: self.up.map_or(d.up, UpAxis::from),
            background: self.background,
            supersample: self.supersample,
            colormap: self.colormap.map_or(d.colormap, Colormap::from),
            gamma: self.gamma.unwrap_or(d.gamma),
            colorbar: !self.no_colorbar,
            ..d
        }
    }
}

pub fn run(args: Args) -> Result<()> {
    let start = Instant::now();
    let params = args.params();
    params.check()?;
    if !args.titles.is_empty() && args.titles.len() != args.maps.len() {
        bail!(
            "{} --title for {} --map: give one title per map, or none",
            args.titles.len(),
            args.maps.len()
        );
    }
    let prepared = args.mesh.open()?;
    let mesh = &prepared.mesh;
    let name = args.mesh.mesh.display().to_string();
    let image = render_files(mesh, &name, &args.maps, &args.titles, &params)?;
    save_png(&args.out, &image)?;
    println!(
        "rendered {} map(s) x {} view(s) of {} faces ({} x {} px) in {:.2} s; wrote {}",
        args.maps.len(),
        params.views,
        mesh.face_count(),
        image.width(),
        image.height(),
        secs(start),
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hex_colours() {
        assert_eq!(parse_hex_colour("#ff8000"), Ok([255, 128, 0]));
        assert_eq!(parse_hex_colour("000000"), Ok([0, 0, 0]));
        assert!(parse_hex_colour("fff").is_err());
        assert!(parse_hex_colour("gg0000").is_err());
    }
}

//! `meshgaze render`: PNG figures of saliency maps, one row of shaded views per map with a
//! shared colour bar.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use meshgaze_export::read_values;
use meshgaze_render::{check_map, save_png, Colormap, RenderParams, Renderer, UpAxis};

use super::common::{secs, MeshArgs};
use super::gt::ColormapArg;
use super::simulate::UpAxisArg;

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: MeshArgs,
    /// A map in [0, 1] (.npy, or text with one value per line): one value per vertex
    /// (`vertex_saliency.npy`) or per face
    /// (`face_saliency.npy`). Repeat for a figure with one row per map.
    #[arg(long = "map", value_name = "NPY", required = true)]
    maps: Vec<PathBuf>,
    /// Title of each row, in the order of `--map` (one per map). Without titles a single map
    /// gets no title strip and several maps are titled by their file names.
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

/// Default row titles: the file stems, or the parent folders' names when the stems are all
/// the same (`srs_euclidean/vertex_saliency.npy`, `vcs_hcd/vertex_saliency.npy`).
fn default_titles(maps: &[PathBuf]) -> Vec<String> {
    let name = |p: Option<&std::ffi::OsStr>| p.map(|s| s.to_string_lossy().into_owned());
    let stems: Vec<Option<String>> = maps.iter().map(|p| name(p.file_stem())).collect();
    let distinct = |v: &[Option<String>]| {
        v.iter().all(Option::is_some)
            && v.iter()
                .enumerate()
                .all(|(i, a)| v[..i].iter().all(|b| b != a))
    };
    if distinct(&stems) {
        return stems.into_iter().flatten().collect();
    }
    let parents: Vec<Option<String>> = maps
        .iter()
        .map(|p| name(p.parent().and_then(Path::file_name)))
        .collect();
    if distinct(&parents) {
        return parents.into_iter().flatten().collect();
    }
    maps.iter().map(|p| p.display().to_string()).collect()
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
    let mut maps = Vec::with_capacity(args.maps.len());
    for path in &args.maps {
        let values = read_values(path)?;
        check_map(mesh, &values, &path.display().to_string())?;
        maps.push(values);
    }
    let renderer = Renderer::new(mesh).with_context(|| args.mesh.mesh.display().to_string())?;
    let image = if maps.len() == 1 && args.titles.is_empty() {
        renderer.render_map(&maps[0], &params)?
    } else {
        let titles = if args.titles.is_empty() {
            default_titles(&args.maps)
        } else {
            args.titles.clone()
        };
        let panels: Vec<(&str, &[f32])> = titles
            .iter()
            .map(String::as_str)
            .zip(maps.iter().map(Vec::as_slice))
            .collect();
        renderer.figure(&panels, &params)?
    };
    save_png(&args.out, &image)?;
    println!(
        "rendered {} map(s) x {} view(s) of {} faces ({} x {} px) in {:.2} s; wrote {}",
        maps.len(),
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
    fn hex_colours_and_default_titles() {
        assert_eq!(parse_hex_colour("#ff8000"), Ok([255, 128, 0]));
        assert_eq!(parse_hex_colour("000000"), Ok([0, 0, 0]));
        assert!(parse_hex_colour("fff").is_err());
        assert!(parse_hex_colour("gg0000").is_err());
        let p = |s: &str| PathBuf::from(s);
        assert_eq!(
            default_titles(&[p("a/truth.npy"), p("a/hcd.npy")]),
            vec!["truth", "hcd"]
        );
        assert_eq!(
            default_titles(&[
                p("run/srs_euclidean/vertex_saliency.npy"),
                p("run/vcs_hcd/vertex_saliency.npy")
            ]),
            vec!["srs_euclidean", "vcs_hcd"]
        );
        assert_eq!(
            default_titles(&[p("x/v.npy"), p("x/v.npy")]),
            vec!["x/v.npy", "x/v.npy"]
        );
    }
}

//! Figures of map files: reading each map, default row titles from the files' folders and the
//! `summary.json` beside them, and the display range of maps outside [0, 1]
//! (`meshgaze render`).

use std::path::{Path, PathBuf};

use image::RgbImage;
use meshgaze_export::read_values;
use meshgaze_mesh::Mesh;

use crate::{check_map, short_number, RenderError, RenderParams, Renderer};

/// The figure of `maps` (files: `.npy` or text, one value per vertex or face) on `mesh`: one
/// row per map under its title (`titles`, or [`default_titles`] when empty; none for a single
/// untitled map), maps outside [0, 1] scaled for display with their range in the title or on
/// the shared colour bar.
pub fn render_files(
    mesh: &Mesh,
    mesh_name: &str,
    maps: &[PathBuf],
    titles: &[String],
    params: &RenderParams,
) -> Result<RgbImage, RenderError> {
    let mut values_of = Vec::with_capacity(maps.len());
    let mut ranges = Vec::with_capacity(maps.len());
    for path in maps {
        let values = read_values(path)?;
        check_map(mesh, &values, &path.display().to_string())?;
        let range = display_range(&values);
        values_of.push(range.map_or(values.clone(), |r| scale_to_unit(&values, r)));
        ranges.push(range);
    }
    // One bar for all rows: it shows the range when every map has the same one; otherwise
    // the bar reads 0 to 1 and each scaled row's title gives its range.
    let shared = ranges.iter().all(|r| *r == ranges[0]);
    let params = RenderParams {
        bar_range: if shared { ranges[0] } else { None },
        ..params.clone()
    };
    let renderer = Renderer::new(mesh).map_err(|e| match e {
        RenderError::Mesh(m) => RenderError::Mesh(format!("{mesh_name}: {m}")),
        e => e,
    })?;
    if values_of.len() == 1 && titles.is_empty() {
        return renderer.render_map(&values_of[0], &params);
    }
    let mut titles = if titles.is_empty() {
        default_titles(maps)
    } else {
        titles.to_vec()
    };
    if !shared {
        for (t, r) in titles.iter_mut().zip(&ranges) {
            if let Some(r) = r {
                *t = format!("{t} [{}]", range_text(*r));
            }
        }
    }
    let panels: Vec<(&str, &[f32])> = titles
        .iter()
        .map(String::as_str)
        .zip(values_of.iter().map(Vec::as_slice))
        .collect();
    renderer.figure(&panels, &params)
}

/// Default row titles: `<folder>/<stem>`, or just the stems when all maps share a folder, or
/// just the folders when all stems are the same (`srs_euclidean`, `vcs_hcd`); the whole paths
/// if even those collide. A `summary.json` beside a map adds its pipeline (`(VCS + HCD)`).
pub fn default_titles(maps: &[PathBuf]) -> Vec<String> {
    let name = |p: Option<&std::ffi::OsStr>| p.map(|s| s.to_string_lossy().into_owned());
    let stems: Vec<Option<String>> = maps.iter().map(|p| name(p.file_stem())).collect();
    let parents: Vec<Option<String>> = maps
        .iter()
        .map(|p| name(p.parent().and_then(Path::file_name)))
        .collect();
    let distinct = |v: &[Option<String>]| {
        v.iter().all(Option::is_some)
            && v.iter()
                .enumerate()
                .all(|(i, a)| v[..i].iter().all(|b| b != a))
    };
    let same_folder = maps.iter().all(|p| p.parent() == maps[0].parent());
    let both: Vec<Option<String>> = parents
        .iter()
        .zip(&stems)
        .map(|(p, s)| match (p, s) {
            (Some(p), Some(s)) => Some(format!("{p}/{s}")),
            (None, s) => s.clone(),
            _ => None,
        })
        .collect();
    let titles: Vec<String> = if same_folder && distinct(&stems) {
        stems.into_iter().flatten().collect()
    } else if stems.iter().all(|s| *s == stems[0]) && distinct(&parents) {
        parents.into_iter().flatten().collect()
    } else if distinct(&both) {
        both.into_iter().flatten().collect()
    } else {
        maps.iter().map(|p| p.display().to_string()).collect()
    };
    titles
        .into_iter()
        .zip(maps)
        .map(|(t, p)| match pipeline_beside(p) {
            Some(pipeline) if !t.contains(&pipeline.to_lowercase().replace(" + ", "_")) => {
                format!("{t} ({pipeline})")
            }
            _ => t,
        })
        .collect()
}

/// The pipeline recorded in the `summary.json` beside `map`: `VCS + HCD` for `run`, `VCS`
/// for `sample`, `HCD` for `diffuse`; none without a readable summary.
fn pipeline_beside(map: &Path) -> Option<String> {
    let text = std::fs::read_to_string(map.parent()?.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let strategy = v
        .get("strategy")
        .or_else(|| v.get("sampling").and_then(|s| s.get("strategy")))
        .and_then(|s| s.as_str());
    let method = v
        .get("diffusion")
        .and_then(|d| d.get("method"))
        .and_then(|m| m.as_str());
    let parts: Vec<String> = [strategy, method]
        .into_iter()
        .flatten()
        .map(str::to_uppercase)
        .collect();
    (!parts.is_empty()).then(|| parts.join(" + "))
}

/// The range `[lo, hi]` a map is shown over: `None` for a map in [0, 1] (shown as it is), else
/// `[0, max]` for a non-negative map (raw hits: 0 keeps the colour of no hits) or `[min, max]`,
/// over the finite values.
fn display_range(values: &[f32]) -> Option<[f64; 2]> {
    let finite = values.iter().filter(|v| v.is_finite()).map(|&v| v as f64);
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if lo > hi || (lo >= 0.0 && hi <= 1.0) {
        return None;
    }
    let lo = lo.min(0.0);
    Some([lo, if hi > lo { hi } else { lo + 1.0 }])
}

/// `values` scaled from `range` to [0, 1] for display.
fn scale_to_unit(values: &[f32], [lo, hi]: [f64; 2]) -> Vec<f32> {
    values
        .iter()
        .map(|&v| ((v as f64 - lo) / (hi - lo)) as f32)
        .collect()
}

/// A range for the labels: `[0, 0.8123]` as `0 to 0.8123`.
fn range_text([lo, hi]: [f64; 2]) -> String {
    format!("{} to {}", short_number(lo), short_number(hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_titles_tell_the_maps_apart() {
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
        // Different folders and stems: both, so that neither alone is mistaken for the other.
        assert_eq!(
            default_titles(&[p("a/face_hits.npy"), p("b/vertex_saliency.npy")]),
            vec!["a/face_hits", "b/vertex_saliency"]
        );
        assert_eq!(
            default_titles(&[p("r1/gt/v.npy"), p("r2/gt/v.npy")]),
            vec!["r1/gt/v.npy", "r2/gt/v.npy"]
        );
    }

    #[test]
    fn the_pipeline_of_a_summary_beside_the_map_joins_its_title() {
        let tmp = tempfile::tempdir().unwrap();
        let run = tmp.path().join("run1");
        let hits = tmp.path().join("hits");
        std::fs::create_dir_all(&run).unwrap();
        std::fs::create_dir_all(&hits).unwrap();
        std::fs::write(
            run.join("summary.json"),
            r#"{"diffusion": {"method": "hcd"}, "sampling": {"strategy": "vcs"}}"#,
        )
        .unwrap();
        std::fs::write(hits.join("summary.json"), r#"{"strategy": "srs"}"#).unwrap();
        let maps = [run.join("vertex_saliency.npy"), hits.join("face_hits.npy")];
        assert_eq!(
            default_titles(&maps),
            vec!["run1/vertex_saliency (VCS + HCD)", "hits/face_hits (SRS)"]
        );
        // A folder already named for its pipeline is not named twice.
        let named = tmp.path().join("vcs_hcd");
        std::fs::create_dir_all(&named).unwrap();
        std::fs::copy(run.join("summary.json"), named.join("summary.json")).unwrap();
        let maps = [named.join("v.npy"), run.join("v.npy")];
        assert_eq!(default_titles(&maps), vec!["vcs_hcd", "run1 (VCS + HCD)"]);
    }

    #[test]
    fn maps_outside_the_unit_range_are_scaled_for_display() {
        assert_eq!(display_range(&[0.0, 0.5, 1.0]), None);
        assert_eq!(display_range(&[]), None);
        assert_eq!(display_range(&[0.0, 3.0, 812.0]), Some([0.0, 812.0]));
        assert_eq!(display_range(&[2.0, 4.0]), Some([0.0, 4.0]));
        assert_eq!(display_range(&[-0.5, 0.25, f32::NAN]), Some([-0.5, 0.25]));
        assert_eq!(display_range(&[-2.0, -2.0]), Some([-2.0, -1.0]));
        assert_eq!(
            scale_to_unit(&[0.0, 203.0, 812.0], [0.0, 812.0]),
            vec![0.0, 0.25, 1.0]
        );
        assert_eq!(range_text([0.0, 812.0]), "0 to 812");
        assert_eq!(range_text([-0.5, 1.25e6]), "-0.5 to 1.25e6");
    }
}

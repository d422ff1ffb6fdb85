//! The ground-truth stages shared by `diffuse`, `run` and `demo`: diffusion (Eq. 9), map
//! (Eqs. 10-11, normalization, gamma, colour), outputs, and internal consistency (Eq. 12).

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Result};
use clap::ValueEnum;
use meshgaze_diffusion::{diffuse_with_progress, DiffusionParams, HcdMode, Method};
use meshgaze_export::write_json;
use meshgaze_map::{build_map, Colormap, MapParams, SaliencyMap};
use meshgaze_mesh::PreparedMesh;
pub use meshgaze_study::ablation::pipeline_name;
use meshgaze_study::{random_halves, stream};
use serde::Serialize;

use super::acquisition::Hits;
use super::records::{GtRecord, Provenance};

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum MethodArg {
    Hcd,
    Euclidean,
    Direct,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum HcdModeArg {
    Geodesic,
    Heat,
}

#[derive(ValueEnum, Clone, Copy, Debug)]
pub enum ColormapArg {
    Jet,
    Turbo,
    Viridis,
    Gray,
}

/// Diffusion and map flags; unset flags keep the defaults of [`DiffusionParams`] and
/// [`MapParams`].
#[derive(clap::Args, Debug, Clone, Default)]
pub struct GtArgs {
    /// HCD evaluation: truncated geodesics (faithful to Eq. 9) or the heat kernel
    /// [default: geodesic].
    #[arg(long, value_enum)]
    pub hcd_mode: Option<HcdModeArg>,
    /// sigma_2 as a fraction of the AABB diagonal [default: 0.02].
    #[arg(long)]
    pub sigma: Option<f64>,
    /// Kernel cut-off in sigmas [default: 3].
    #[arg(long)]
    pub cutoff_sigmas: Option<f64>,
    /// Geodesic mode: cluster scale r in sigmas; hit faces within 2 r of a seed share its
    /// search, 0 searches from every hit face [default: 0.5].
    #[arg(long)]
    pub merge_radius_sigmas: Option<f64>,
    /// Heat mode: linear solves with one factorisation [default: 4].
    #[arg(long)]
    pub heat_steps: Option<u32>,
    /// lambda of the Laplacian smoothing, Eq. 11 [default: 0.5].
    #[arg(long)]
    pub smoothing_lambda: Option<f64>,
    /// Iterations of Eq. 11 [default: 10].
    #[arg(long)]
    pub smoothing_iterations: Option<u32>,
    /// Display gamma [default: 0.5].
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Colormap of the PLY colours [default: jet].
    #[arg(long, value_enum)]
    pub colormap: Option<ColormapArg>,
}

impl GtArgs {
    /// Errors on flags that `method` would ignore (a recorded parameter that did nothing), for
    /// the commands that build one method; `--compare` and the studies use them all.
    pub fn check_for(&self, method: Method) -> Result<()> {
        let kernel = [
            ("--sigma", self.sigma.is_some()),
            ("--cutoff-sigmas", self.cutoff_sigmas.is_some()),
        ];
        let hcd = [
            ("--hcd-mode", self.hcd_mode.is_some()),
            ("--merge-radius-sigmas", self.merge_radius_sigmas.is_some()),
            ("--heat-steps", self.heat_steps.is_some()),
        ];
        let (ignored, why): (Vec<&str>, &str) = match method {
            Method::Direct => (
                kernel.iter().chain(&hcd).filter(|f| f.1).map(|f| f.0).collect(),
                "--method direct has no kernel",
            ),
            Method::Euclidean => (
                hcd.iter().filter(|f| f.1).map(|f| f.0).collect(),
                "these set how HCD evaluates its kernel, and --method euclidean is not HCD (drop them, or use --method hcd)",
            ),
            Method::Hcd => match self.hcd_mode {
                Some(HcdModeArg::Heat) if self.merge_radius_sigmas.is_some() => (
                    vec!["--merge-radius-sigmas"],
                    "it clusters the geodesic searches, and --hcd-mode heat has none",
                ),
                Some(HcdModeArg::Geodesic) | None if self.heat_steps.is_some() => (
                    vec!["--heat-steps"],
                    "it sets the heat method's solves, and the HCD mode is geodesic (pass --hcd-mode heat)",
                ),
                _ => (Vec::new(), ""),
            },
        };
        if !ignored.is_empty() {
            bail!("{} would be ignored: {why}", ignored.join(", "));
        }
        Ok(())
    }

    pub fn diffusion(&self, method: Method) -> Result<DiffusionParams> {
        let d = DiffusionParams::default();
        let p = DiffusionParams {
            method,
            hcd_mode: match self.hcd_mode {
                Some(HcdModeArg::Geodesic) => HcdMode::Geodesic,
                Some(HcdModeArg::Heat) => HcdMode::Heat,
                None => d.hcd_mode,
            },
            sigma: self.sigma.unwrap_or(d.sigma),
            cutoff_sigmas: self.cutoff_sigmas.unwrap_or(d.cutoff_sigmas),
            merge_radius_sigmas: self.merge_radius_sigmas.unwrap_or(d.merge_radius_sigmas),
            heat_steps: self.heat_steps.unwrap_or(d.heat_steps),
        };
        p.check().map_err(anyhow::Error::msg)?;
        Ok(p)
    }

    pub fn map(&self) -> Result<MapParams> {
        let d = MapParams::default();
        let p = MapParams {
            smoothing_lambda: self.smoothing_lambda.unwrap_or(d.smoothing_lambda),
            smoothing_iterations: self.smoothing_iterations.unwrap_or(d.smoothing_iterations),
            gamma: self.gamma.unwrap_or(d.gamma),
            colormap: self.colormap.map_or(d.colormap, Colormap::from),
        };
        p.check().map_err(anyhow::Error::msg)?;
        Ok(p)
    }
}

impl From<ColormapArg> for Colormap {
    fn from(c: ColormapArg) -> Colormap {
        match c {
            ColormapArg::Jet => Colormap::Jet,
            ColormapArg::Turbo => Colormap::Turbo,
            ColormapArg::Viridis => Colormap::Viridis,
            ColormapArg::Gray => Colormap::Gray,
        }
    }
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Method {
        match m {
            MethodArg::Hcd => Method::Hcd,
            MethodArg::Euclidean => Method::Euclidean,
            MethodArg::Direct => Method::Direct,
        }
    }
}

/// `hcd (geodesic)`, `euclidean`, `direct`.
pub fn method_name(diffusion: &DiffusionParams) -> String {
    match diffusion.method {
        Method::Hcd => format!("HCD ({:?})", diffusion.hcd_mode).to_lowercase(),
        m => format!("{m:?}").to_lowercase(),
    }
}

/// Seconds spent in each ground-truth stage.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct GtTimings {
    pub diffusion_s: f64,
    pub map_s: f64,
}

/// Steps 3-6 for one set of per-face hits (counts or weights).
pub fn ground_truth(
    prepared: &PreparedMesh,
    face_hits: &[f64],
    diffusion: &DiffusionParams,
    map: &MapParams,
) -> Result<(SaliencyMap, GtTimings)> {
    if face_hits.len() != prepared.mesh.faces.len() {
        bail!(
            "the hits have {} values but the mesh has {} faces (was it sampled on another mesh?)",
            face_hits.len(),
            prepared.mesh.faces.len()
        );
    }
    let t = Instant::now();
    let bar = crate::progress::bar(0, &method_name(diffusion));
    let s_diff = diffuse_with_progress(
        &prepared.mesh,
        &prepared.topology,
        face_hits,
        diffusion,
        &|d, n| {
            bar.set_length(n);
            bar.set_position(d);
        },
    );
    let diffusion_s = t.elapsed().as_secs_f64();
    bar.set_message("mapping");
    let t = Instant::now();
    let gt = build_map(&prepared.topology, &s_diff, map);
    bar.finish_and_clear();
    Ok((
        gt,
        GtTimings {
            diffusion_s,
            map_s: t.elapsed().as_secs_f64(),
        },
    ))
}

/// Writes `vertex_saliency.npy`, `face_saliency.npy`, `saliency.ply` and `summary.json`.
pub fn write_ground_truth(
    dir: &Path,
    prepared: &PreparedMesh,
    gt: &SaliencyMap,
    record: &GtRecord,
) -> Result<()> {
    meshgaze_batch::write_ground_truth(dir, &prepared.mesh, gt)?;
    write_json(&dir.join("summary.json"), record)?;
    Ok(())
}

/// Internal consistency of one pipeline: Eq. 12 (odd vs even samples) and split-half by
/// subject (mean over `splits` random halves, seeded).
#[derive(Debug, Clone, Serialize)]
pub struct Consistency {
    /// IC = CC(psi(E_odd), psi(E_even)) on vertex saliency.
    pub ic_odd_even: Option<f64>,
    /// Mean CC of the maps of two random halves of the subjects.
    pub ic_split_half: Option<f64>,
    pub split_half_values: Vec<f64>,
}

pub fn consistency(
    prepared: &PreparedMesh,
    hits: &Hits,
    diffusion: &DiffusionParams,
    map: &MapParams,
    splits: usize,
    seed: u64,
) -> Result<Consistency> {
    let psi = |h: &[f64]| -> Result<Vec<f32>> {
        Ok(ground_truth(prepared, h, diffusion, map)?.0.vertex_saliency)
    };
    let ic_odd_even = meshgaze_metrics::cc(&psi(&hits.odd())?, &psi(&hits.even())?);
    let n = hits.subjects();
    let mut values = Vec::new();
    if n >= 2 {
        for k in 0..splits {
            // The same seeded random halves as `meshgaze study`.
            let (a, b) = random_halves(n, &mut stream(seed, 1, k as u64));
            if let Some(c) =
                meshgaze_metrics::cc(&psi(&hits.sum_subjects(&a))?, &psi(&hits.sum_subjects(&b))?)
            {
                values.push(c);
            }
        }
    }
    Ok(Consistency {
        ic_odd_even,
        ic_split_half: (!values.is_empty())
            .then(|| values.iter().sum::<f64>() / values.len() as f64),
        split_half_values: values,
    })
}

/// The `summary.json` of one ground truth: parameters, mesh hash, timings, warnings. The
/// caller adds where the mesh and hits came from.
pub fn gt_record<'a>(
    prepared: &'a PreparedMesh,
    diffusion: &'a DiffusionParams,
    map: &'a MapParams,
    gt: &SaliencyMap,
    timings: GtTimings,
) -> GtRecord<'a> {
    GtRecord {
        provenance: Provenance::now(),
        faces: prepared.mesh.faces.len(),
        vertices: prepared.mesh.positions.len(),
        mesh_hash: &prepared.report.hash,
        mesh: None,
        hits: None,
        sampling: None,
        diffusion,
        map,
        sigma_in_mesh_units: diffusion.sigma * prepared.report.aabb_diagonal as f64,
        timings_s: timings,
        empty: gt.empty,
        warning: gt.empty.then_some("no hits: the map is all zeros"),
    }
}

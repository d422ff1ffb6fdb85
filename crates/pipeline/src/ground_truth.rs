//! The ground truth of per-face hits on a [`PreparedDiffusion`] (steps 3-6): diffusion (Eq. 9),
//! face-to-vertex mapping (Eq. 10), Laplacian smoothing, normalisation and colour.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Result};
use meshgaze_diffusion::{DiffusionParams, Method, PreparedDiffusion};
use meshgaze_export::{write_json, write_mesh_ply, write_npy};
use meshgaze_map::{build_map, face_to_vertex, laplacian_smooth, MapParams, SaliencyMap};
use meshgaze_mesh::{Mesh, PreparedMesh};
use serde::Serialize;

use crate::progress::Progress;
use crate::records::{GtRecord, GtTimings, HitsSource, Provenance};
use crate::secs;

/// `hcd (geodesic)`, `euclidean`, `direct`: the label of a diffusion's progress bar.
pub fn method_name(diffusion: &DiffusionParams) -> String {
    match diffusion.method {
        Method::Hcd => format!("HCD ({:?})", diffusion.hcd_mode).to_lowercase(),
        m => format!("{m:?}").to_lowercase(),
    }
}

/// Steps 3-6 for one set of per-face hits (counts or weights) on `kernel`, built for
/// `prepared`'s mesh. The hits must have one value per face.
pub fn ground_truth(
    prepared: &PreparedMesh,
    kernel: &PreparedDiffusion,
    face_hits: &[f64],
    map: &MapParams,
    progress: &dyn Progress,
) -> Result<(SaliencyMap, GtTimings)> {
    if face_hits.len() != prepared.mesh.faces.len() {
        bail!(
            "the hits have {} values but the mesh has {} faces (was it sampled on another mesh?)",
            face_hits.len(),
            prepared.mesh.faces.len()
        );
    }
    let t = Instant::now();
    // Its length comes with the first report.
    progress.start(&method_name(kernel.params()), 1);
    let s_diff = kernel.diffuse_with_progress(face_hits, &|d, n| progress.set(d, n));
    let diffusion_s = secs(t);
    progress.phase("mapping");
    let t = Instant::now();
    let gt = build_map(&prepared.topology, &s_diff, map);
    progress.finish();
    let timings = GtTimings {
        kernel_s: None,
        diffusion_s,
        map_s: secs(t),
    };
    Ok((gt, timings))
}

/// The vertex saliency of `face_hits` on `kernel` without timings or progress: psi of Eq. 12,
/// and the maps of the ablation studies. Lengths are the caller's to check.
pub fn saliency_map(
    prepared: &PreparedMesh,
    kernel: &PreparedDiffusion,
    face_hits: &[f64],
    map: &MapParams,
) -> SaliencyMap {
    build_map(&prepared.topology, &kernel.diffuse(face_hits), map)
}

/// Steps 3-5 for one set of hit counts, before normalization: additive over subjects, so the
/// studies sum per-subject fields to form any subset's map (normalized, it is
/// [`saliency_map`]'s vertex saliency up to rounding).
pub fn unnormalized_field(
    prepared: &PreparedMesh,
    kernel: &PreparedDiffusion,
    hits: &[u32],
    map: &MapParams,
) -> Vec<f32> {
    let vertices = prepared.mesh.positions.len();
    if hits.iter().all(|&h| h == 0) {
        return vec![0.0; vertices];
    }
    let raw: Vec<f64> = hits.iter().map(|&h| h as f64).collect();
    let s_diff = kernel.diffuse(&raw);
    let vertex = face_to_vertex(&prepared.topology, &s_diff);
    laplacian_smooth(
        &prepared.topology,
        &vertex,
        map.smoothing_lambda,
        map.smoothing_iterations,
    )
    .into_iter()
    .map(|v| v as f32)
    .collect()
}

/// [`ground_truth`] for a diffusion built for this one map.
pub fn ground_truth_once(
    prepared: &PreparedMesh,
    face_hits: &[f64],
    diffusion: &DiffusionParams,
    map: &MapParams,
    progress: &dyn Progress,
) -> Result<(SaliencyMap, GtTimings)> {
    let t = Instant::now();
    let kernel = PreparedDiffusion::for_one_map(&prepared.mesh, &prepared.topology, diffusion);
    let kernel_s = secs(t);
    let (gt, timings) = ground_truth(prepared, &kernel, face_hits, map, progress)?;
    Ok((
        gt,
        GtTimings {
            kernel_s: Some(kernel_s),
            ..timings
        },
    ))
}

/// The `summary.json` of one ground truth: parameters, mesh hash, timings, warnings and the
/// hits it was built from. The caller adds where the mesh came from.
pub fn gt_record<'a>(
    prepared: &'a PreparedMesh,
    diffusion: &'a DiffusionParams,
    map: &'a MapParams,
    built_from: &'a HitsSource,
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
        built_from,
        sampling: None,
        diffusion,
        map,
        sigma_in_mesh_units: diffusion.sigma * prepared.report.aabb_diagonal as f64,
        timings_s: timings,
        empty: gt.empty,
        warning: gt.empty.then_some("no hits: the map is all zeros"),
    }
}

/// Writes `vertex_saliency.npy`, `face_saliency.npy` and `saliency.ply` of one map into `dir`
/// (a staging folder); its `summary.json` is the caller's record.
pub fn write_ground_truth(dir: &Path, mesh: &Mesh, gt: &SaliencyMap) -> Result<()> {
    write_npy(&dir.join("vertex_saliency.npy"), &gt.vertex_saliency)?;
    write_npy(&dir.join("face_saliency.npy"), &gt.face_saliency)?;
    write_mesh_ply(
        &dir.join("saliency.ply"),
        mesh,
        Some(&gt.colors),
        Some(&gt.vertex_saliency),
        &["meshgaze saliency: quality = vertex saliency in [0, 1], colour = colormap(quality ^ gamma)".to_string()],
    )?;
    Ok(())
}

/// [`write_ground_truth`] and the map's `summary.json`.
pub fn write_map(dir: &Path, mesh: &Mesh, gt: &SaliencyMap, record: &impl Serialize) -> Result<()> {
    write_ground_truth(dir, mesh, gt)?;
    write_json(&dir.join("summary.json"), record)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use meshgaze_diffusion::{diffuse, HcdMode};
    use meshgaze_mesh::procedural;

    use super::*;
    use crate::progress::Quiet;

    /// The one composition equals the stages called one by one, for every method, and the
    /// kernel shared between maps changes nothing.
    #[test]
    fn ground_truth_is_the_stages_in_order() {
        let p = PreparedMesh::procedural(procedural::icosphere(1.0, 3));
        let faces = p.mesh.faces.len();
        let hits: Vec<f64> = (0..faces).map(|f| ((f * 7) % 5) as f64).collect();
        let map = MapParams::default();
        for (method, hcd_mode) in [
            (Method::Direct, HcdMode::Geodesic),
            (Method::Euclidean, HcdMode::Geodesic),
            (Method::Hcd, HcdMode::Geodesic),
            (Method::Hcd, HcdMode::Heat),
        ] {
            let params = DiffusionParams {
                method,
                hcd_mode,
                ..DiffusionParams::default()
            };
            let expected = build_map(
                &p.topology,
                &diffuse(&p.mesh, &p.topology, &hits, &params),
                &map,
            );
            let kernel = PreparedDiffusion::new(&p.mesh, &p.topology, &params);
            for _ in 0..2 {
                let (gt, t) = ground_truth(&p, &kernel, &hits, &map, &Quiet).unwrap();
                assert_eq!(gt.vertex_saliency, expected.vertex_saliency, "{method:?}");
                assert_eq!(gt.face_saliency, expected.face_saliency, "{method:?}");
                assert!(t.diffusion_s >= 0.0 && t.map_s >= 0.0);
            }
            let once = ground_truth_once(&p, &hits, &params, &map, &Quiet)
                .unwrap()
                .0;
            assert_eq!(once.vertex_saliency, expected.vertex_saliency);
        }
    }

    #[test]
    fn hits_of_another_mesh_are_an_error_naming_both_counts() {
        let p = PreparedMesh::procedural(procedural::icosphere(1.0, 1));
        let e = ground_truth_once(
            &p,
            &[1.0; 3],
            &DiffusionParams::default(),
            &MapParams::default(),
            &Quiet,
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("3 values") && e.contains(&format!("{} faces", p.mesh.faces.len())),
            "{e}"
        );
    }

    /// Summed per-subject fields, normalized, are the map of the summed hits (linearity of
    /// steps 3-5).
    #[test]
    fn fields_add_up_to_the_map_of_the_summed_hits() {
        let p = PreparedMesh::procedural(procedural::icosphere(1.0, 2));
        let faces = p.mesh.faces.len();
        let kernel = PreparedDiffusion::new(&p.mesh, &p.topology, &DiffusionParams::default());
        let map = MapParams::default();
        let a: Vec<u32> = (0..faces).map(|f| u32::from(f % 11 == 0)).collect();
        let b: Vec<u32> = (0..faces).map(|f| u32::from(f % 13 == 1) * 2).collect();
        let (fa, fb) = (
            unnormalized_field(&p, &kernel, &a, &map),
            unnormalized_field(&p, &kernel, &b, &map),
        );
        let sum: Vec<f64> = fa.iter().zip(&fb).map(|(x, y)| f64::from(x + y)).collect();
        let summed: Vec<f64> = a.iter().zip(&b).map(|(x, y)| f64::from(x + y)).collect();
        let direct = saliency_map(&p, &kernel, &summed, &map).vertex_saliency;
        let normalized = meshgaze_map::normalize_min_max(&sum);
        for (x, y) in normalized.iter().zip(&direct) {
            assert!((f64::from(*x) - f64::from(*y)).abs() < 1e-5, "{x} vs {y}");
        }
        assert!(unnormalized_field(&p, &kernel, &vec![0; faces], &map)
            .iter()
            .all(|&v| v == 0.0));
    }
}

//! `heat` and `geodesic` HCD agree on the real meshes of `../shared/meshes` (skipped when the
//! folder is absent).

use std::path::Path;

use meshgaze_diffusion::{diffuse, DiffusionParams, HcdMode, Method};
use meshgaze_mesh::PreparedMesh;

/// The meshes `files` of `../shared/meshes` that exist, loaded; none (with a note) when the
/// folder is absent.
fn real_meshes<'a>(files: &[&'a str]) -> Vec<(&'a str, PreparedMesh)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes");
    if !root.is_dir() {
        eprintln!("skipping: ../shared/meshes not found");
        return Vec::new();
    }
    files
        .iter()
        .filter_map(|&file| {
            let path = root.join(file);
            if !path.is_file() {
                eprintln!("skipping {file}: not found");
                return None;
            }
            Some((
                file,
                PreparedMesh::open(&path, &Default::default()).expect(file),
            ))
        })
        .collect()
}

#[test]
fn heat_and_geodesic_agree_on_real_meshes() {
    for (file, p) in real_meshes(&[
        "lt100k/spot/spot.obj",
        "lt100k/lilium.ply",
        "lt100k/armadillo_29k.ply",
        "lt100k/stanford_bunny.ply",
        "100k_200k/ogre.ply",
        "200k_300k/dragon_res2.ply",
    ]) {
        let nf = p.mesh.faces.len();
        // Rays never hit degenerate faces (the caster skips them), so neither do these hits.
        let mut degenerate = vec![false; nf];
        for f in p.mesh.degenerate_faces() {
            degenerate[f as usize] = true;
        }
        // Sparse, uneven hits: about one face in 150, counts 1-9 (a hashed pattern, seeded).
        let hits: Vec<f64> = (0..nf as u64)
            .map(|f| {
                let h = f.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 40;
                if h % 150 == 0 && !degenerate[f as usize] {
                    (1 + h % 9) as f64
                } else {
                    0.0
                }
            })
            .collect();
        let run = |mode| {
            diffuse(
                &p.mesh,
                &p.topology,
                &hits,
                &DiffusionParams {
                    method: Method::Hcd,
                    hcd_mode: mode,
                    ..Default::default()
                },
            )
        };
        let (g, h) = (run(HcdMode::Geodesic), run(HcdMode::Heat));
        assert!(g.iter().chain(&h).all(|v| v.is_finite()), "{file}");
        let cc = meshgaze_metrics::cc(&g, &h).unwrap_or(f64::NAN);
        eprintln!("{file}: CC(heat, geodesic) = {cc:.4}");
        assert!(cc > 0.98, "{file}: CC = {cc}");
    }
}

/// Clustered `geodesic` against one search per hit face (`merge_radius_sigmas = 0`, exact graph
/// distances) on real meshes with dense hits (9 faces in 10, as VCS gives): the clustering
/// error stays within 5% of the peak (1% on average) and within 10% of the previous
/// clustering's (`reference::geodesic_diffuse_reference`) on the same input.
#[test]
fn clustering_error_is_bounded_on_real_meshes() {
    use meshgaze_diffusion::reference;
    for (file, p) in real_meshes(&[
        "lt100k/spot/spot.obj",
        "lt100k/lilium.ply",
        "lt100k/armadillo_29k.ply",
    ]) {
        let (mesh, topo) = (&p.mesh, &p.topology);
        let nf = mesh.faces.len();
        let hits: Vec<f64> = (0..nf as u64)
            .map(|f| {
                let h = f.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 40;
                if h % 10 != 0 {
                    (1 + h % 9) as f64
                } else {
                    0.0
                }
            })
            .collect();
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let (cut, r) = (3.0 * sigma, 0.5 * sigma);
        // `diffuse` with these parameters is Eq. 9 with sigma = 0.02 diag, cut-off 3 sigma and
        // clusters of merge_radius_sigmas * sigma.
        let geodesic = |merge_radius_sigmas| {
            diffuse(
                mesh,
                topo,
                &hits,
                &DiffusionParams {
                    method: Method::Hcd,
                    hcd_mode: HcdMode::Geodesic,
                    merge_radius_sigmas,
                    ..Default::default()
                },
            )
        };
        let exact = geodesic(0.0);
        let peak = exact.iter().copied().fold(0.0, f64::max);
        let errors = |s: &[f64]| {
            let d: Vec<f64> = s
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs() / peak)
                .collect();
            (
                d.iter().copied().fold(0.0, f64::max),
                d.iter().sum::<f64>() / nf as f64,
            )
        };
        let (max, mean) = errors(&geodesic(0.5));
        let (old_max, old_mean) = errors(&reference::geodesic_diffuse_reference(
            mesh, topo, &hits, sigma, cut, r,
        ));
        eprintln!(
            "{file}: error largest {max:.4}, mean {mean:.5} of the peak (previous clustering \
             {old_max:.4}, {old_mean:.5})"
        );
        assert!(max < 0.05 && mean < 0.01, "{file}: {max}, {mean}");
        assert!(
            max <= 1.1 * old_max && mean <= 1.1 * old_mean,
            "{file}: {max}, {mean} against {old_max}, {old_mean}"
        );
    }
}

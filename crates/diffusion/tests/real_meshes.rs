//! `heat` and `geodesic` HCD agree on the real meshes of `../shared/meshes` (skipped when the
//! folder is absent).

use std::path::Path;

use meshgaze_diffusion::{diffuse, DiffusionParams, HcdMode, Method};
use meshgaze_mesh::PreparedMesh;

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    meshgaze_metrics::cc(a, b).unwrap_or(f64::NAN)
}

#[test]
fn heat_and_geodesic_agree_on_real_meshes() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes");
    if !root.is_dir() {
        eprintln!("skipping: ../shared/meshes not found");
        return;
    }
    for file in [
        "lt100k/spot/spot.obj",
        "lt100k/lilium.ply",
        "lt100k/armadillo_29k.ply",
        "lt100k/stanford_bunny.ply",
        "100k_200k/ogre.ply",
        "200k_300k/dragon_res2.ply",
    ] {
        let p = PreparedMesh::open(&root.join(file), &Default::default()).expect(file);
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
        let cc = pearson(&g, &h);
        eprintln!("{file}: CC(heat, geodesic) = {cc:.4}");
        assert!(cc > 0.98, "{file}: CC = {cc}");
    }
}

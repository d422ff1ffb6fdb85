//! The real meshes of `../shared/meshes` load and prepare with their documented topology
//! oddities reported, not fatal. Skips when the folder is absent.

use std::path::{Path, PathBuf};

use meshgaze_mesh::{io::LoadOptions, PreparedMesh};

fn shared() -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes");
    p.is_dir().then_some(p)
}

#[test]
fn documented_components_boundaries_and_non_manifold_edges() {
    let Some(root) = shared() else {
        eprintln!("skipping: ../shared/meshes not found");
        return;
    };
    // (file, faces, components, boundary loops, non-manifold edges) from the meshes' README.
    let cases = [
        ("lt100k/spot/spot.obj", 5856, 1, 0, 0),
        (
            "lt100k/bunny10k_textured/bunny10k_textured.obj",
            9999,
            1,
            5,
            0,
        ),
        ("lt100k/lilium.ply", 6590, 1, 1, 0),
        ("lt100k/armadillo_29k.ply", 29170, 1, 0, 0),
        ("lt100k/stanford_bunny.ply", 69451, 1, 5, 0),
        ("200k_300k/igea.ply", 268686, 1, 0, 0),
        ("200k_300k/dragon_res2.ply", 202520, 7, 0, 2534), /* 12 edge-connected */
        ("300k_600k/S1_pial_lh.ply", 305782, 1, 0, 0),
    ];
    for (file, faces, components, loops, non_manifold) in cases {
        let p = PreparedMesh::open(&root.join(file), &LoadOptions::default())
            .unwrap_or_else(|e| panic!("{file}: {e}"));
        let t = &p.report.topology;
        eprintln!("{file}: {t:?} {:?}", p.report.orientation);
        assert_eq!(p.mesh.faces.len(), faces, "{file}");
        // The README counts parts connected by shared vertices; edge-connected components
        // (what diffusion can cross) can only be as many or more.
        assert!(t.components >= components, "{file} components");
        if components == 1 {
            assert_eq!(t.components, 1, "{file} components");
        }
        assert_eq!(t.boundary_loops, loops, "{file} boundary loops");
        assert_eq!(
            t.non_manifold_edges, non_manifold,
            "{file} non-manifold edges"
        );
    }
}

/// The README counts 44 parts of the ogre by shared vertices; meshgaze counts parts connected
/// by shared edges (what geodesic diffusion can cross), and one 4-face piece touches its
/// neighbour only at vertices, so there are 45. Its boundary edges form 12 chains (the README's
/// 5 loops count differently); both are reported, not fatal.
#[test]
fn ogre_parts_touching_at_vertices_are_separate_components() {
    let Some(root) = shared() else {
        eprintln!("skipping: ../shared/meshes not found");
        return;
    };
    let p = PreparedMesh::open(&root.join("100k_200k/ogre.ply"), &LoadOptions::default())
        .expect("ogre loads");
    let t = &p.report.topology;
    assert_eq!(p.mesh.faces.len(), 124_008);
    assert_eq!(t.components, 45);
    assert!(t.boundary_loops >= 5);
    assert_eq!(t.non_manifold_edges, 0);
}

#[test]
fn dragon_vrip_degenerate_faces_are_kept_and_reported() {
    let Some(root) = shared() else {
        eprintln!("skipping: ../shared/meshes not found");
        return;
    };
    let p = PreparedMesh::open(
        &root.join("600k_900k/dragon_vrip.ply"),
        &LoadOptions::default(),
    )
    .expect("dragon_vrip loads");
    assert_eq!(p.mesh.faces.len(), 871_414);
    assert!(p.report.load.degenerate_faces >= 108);
    eprintln!("{:?}", p.report.topology);
}

//! Analytic visibility cases: a plane from the front and from behind, boxes inside boxes,
//! plates hiding plates, isolated vertices.

use super::*;
use glam::Vec3;
use meshgaze_gaze::{MeshRay, Ray};
use meshgaze_mesh::procedural;

fn params() -> SamplingParams {
    SamplingParams::default()
}

fn visible(mesh: &Mesh, eyes: &[DVec3]) -> Vec<bool> {
    let caster = Caster::new(mesh);
    visible_faces(
        mesh,
        &caster,
        eyes,
        &params(),
        vec![false; mesh.faces.len()],
    )
}

/// An axis-aligned cube of half-size `h` centred at `c`, faces wound outward.
fn cube(h: f32, c: Vec3) -> Mesh {
    let mut m = Mesh::default();
    for i in 0..8u32 {
        let bit = |k: u32| if i >> k & 1 == 1 { h } else { -h };
        m.positions.push(c + Vec3::new(bit(0), bit(1), bit(2)));
    }
    for [a, b, c, d] in [
        [0, 4, 6, 2],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 2, 3, 1],
        [4, 5, 7, 6],
    ] {
        m.faces.push([a, b, c]);
        m.faces.push([a, c, d]);
    }
    m
}

/// The six eyes on the axes at distance `r`.
fn axis_eyes(r: f64) -> Vec<DVec3> {
    [DVec3::X, DVec3::Y, DVec3::Z]
        .into_iter()
        .flat_map(|a| [a * r, -a * r])
        .collect()
}

#[test]
fn a_plane_is_visible_from_the_front_and_not_from_behind() {
    let plane = procedural::grid_plane(1.0, 10);
    assert!(visible(&plane, &[DVec3::new(0.1, -0.2, 2.0)])
        .iter()
        .all(|&v| v));
    assert!(visible(&plane, &[DVec3::new(0.1, -0.2, -2.0)])
        .iter()
        .all(|&v| !v));
    // Two-sided meshes are seen from behind too.
    let caster = Caster::new(&plane);
    let two_sided = SamplingParams {
        two_sided: true,
        ..params()
    };
    let back = visible_faces(
        &plane,
        &caster,
        &[DVec3::new(0.0, 0.0, -2.0)],
        &two_sided,
        vec![false; plane.faces.len()],
    );
    assert!(back.iter().all(|&v| v));
    // Grazing: from nearly in the plane, every face is past the threshold (Eq. 5).
    assert!(visible(&plane, &[DVec3::new(30.0, 0.0, 0.5)])
        .iter()
        .all(|&v| !v));
}

#[test]
fn a_box_inside_a_box_is_hidden_and_the_outer_box_is_seen() {
    let mut m = cube(1.0, Vec3::ZERO);
    m.append(&cube(0.3, Vec3::new(0.2, 0.0, 0.0)));
    let v = visible(&m, &axis_eyes(4.0));
    assert!(v[..12].iter().all(|&x| x), "outer box: {v:?}");
    assert!(v[12..].iter().all(|&x| !x), "inner box: {v:?}");
    // From one eye on +z only the top of the outer box (faces 10, 11) faces it.
    let top = visible(&m, &[DVec3::new(0.0, 0.0, 4.0)]);
    let seen: Vec<usize> = (0..top.len()).filter(|&f| top[f]).collect();
    assert_eq!(seen, vec![10, 11]);
}

#[test]
fn a_plate_behind_another_is_hidden_until_seen_past_its_edge() {
    // Two 1 x 1 plates facing +z, 0.05 apart: from straight above the lower one is occluded.
    let m = procedural::parallel_plates(1.0, 4, 0.05);
    let half = m.faces.len() / 2;
    let v = visible(&m, &[DVec3::new(0.0, 0.0, 2.0)]);
    assert!(v[..half].iter().all(|&x| x));
    assert!(v[half..].iter().all(|&x| !x));
    // From low on the +x side, the lower plate's cells nearest that edge (centres at x = 0.375)
    // show under the upper plate, the others stay hidden.
    let v = visible(&m, &[DVec3::new(3.0, 0.0, 0.4)]);
    assert!(v[..half].iter().all(|&x| x));
    let centroids = m.face_centroids();
    for f in half..m.faces.len() {
        assert_eq!(v[f], centroids[f].x > 0.25, "face {f} at {}", centroids[f]);
    }
}

#[test]
fn isolated_vertices_are_never_visible_and_hits_join_the_mask() {
    let mut m = procedural::grid_plane(1.0, 2);
    m.positions.push(Vec3::new(0.0, 0.0, 0.5));
    let isolated = m.positions.len() - 1;
    let faces = visible(&m, &[DVec3::new(0.0, 0.0, 2.0)]);
    let vis = Visibility::from_faces(&m, faces);
    assert!(vis.faces.iter().all(|&x| x));
    assert_eq!(
        (0..vis.vertices.len())
            .filter(|&i| !vis.vertices[i])
            .collect::<Vec<_>>(),
        vec![isolated]
    );
    let counts = vis.counts(&m, 1);
    assert_eq!(
        (
            counts.faces_visible,
            counts.vertices_visible,
            counts.vertices_isolated
        ),
        (8, 9, 1)
    );
    // Seen from behind nothing is visible, until a face has a hit.
    let none = Visibility::from_faces(&m, visible(&m, &[DVec3::new(0.0, 0.0, -2.0)]));
    let hit = none.with_hits(&m, |f| f == 3);
    assert_eq!(hit.faces.iter().filter(|&&x| x).count(), 1);
    assert_eq!(hit.vertices.iter().filter(|&&x| x).count(), 3);
    let known = visible_faces(
        &m,
        &Caster::new(&m),
        &[DVec3::new(0.0, 0.0, -2.0)],
        &params(),
        hit.faces.clone(),
    );
    assert_eq!(known, hit.faces);
}

fn ray_from(origin: DVec3, index: u32) -> MeshRay {
    MeshRay {
        subject: 0,
        index,
        ray: Ray {
            origin,
            direction: DVec3::NEG_Z,
        },
    }
}

#[test]
fn eye_positions_merge_close_ones_and_spread_over_the_rest() {
    let mut rays = Vec::new();
    for k in 0..100 {
        // Ten positions on a line, each repeated with sub-cell jitter.
        let x = (k % 10) as f64;
        rays.push(ray_from(
            DVec3::new(x + 1e-4 * (k / 10) as f64, 0.0, 0.0),
            k,
        ));
    }
    let all = eye_positions(&rays, 0.01, 100);
    assert_eq!(all.len(), 10);
    // Three: the first, then the farthest (x = 9), then the middle (x = 4 or 5: the earlier).
    let three = eye_positions(&rays, 0.01, 3);
    let xs: Vec<f64> = three.iter().map(|p| p.x.round()).collect();
    assert_eq!(xs, vec![0.0, 9.0, 4.0]);
    assert!(eye_positions(&[], 0.01, 3).is_empty());
}

#[test]
fn the_mask_does_not_depend_on_the_thread_count() {
    let mesh = procedural::demo_scene();
    let caster = Caster::new(&mesh);
    let eyes: Vec<DVec3> = (0..12)
        .map(|k| {
            let a = k as f64 * 0.52;
            DVec3::new(1.6 * a.cos(), 1.6 * a.sin(), 0.3 + 0.2 * (k % 3) as f64)
        })
        .collect();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            visible_faces(
                &mesh,
                &caster,
                &eyes,
                &params(),
                vec![false; mesh.faces.len()],
            )
        })
    };
    let one = run(1);
    assert_eq!(one, run(3));
    let n = one.iter().filter(|&&v| v).count();
    assert!(n > mesh.faces.len() / 4 && n < mesh.faces.len(), "{n}");
}

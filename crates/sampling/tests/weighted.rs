//! Duration-weighted hits: unit weights give the counts, weights scale each sample's hits, and
//! the sums do not depend on the number of threads.

use glam::DVec3;
use meshgaze_gaze::MeshRay;
use meshgaze_mesh::{procedural, Mesh};
use meshgaze_sampling::{
    sample_recording, sample_recording_weighted, Caster, FaceHits, SamplingParams,
};

mod common;

fn rays() -> Vec<MeshRay> {
    common::orbit_rays(1500, 0.013, |_| DVec3::ZERO)
}

fn weighted(mesh: &Mesh, rays: &[MeshRay], w: &[f64], threads: usize) -> FaceHits<f64> {
    let caster = Caster::new(mesh);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let p = SamplingParams::default();
    pool.install(|| sample_recording_weighted(mesh, &caster, 3, rays, w, &p, &|_| {}).0)
}

#[test]
fn unit_weights_give_the_counts_and_weights_scale_them() {
    let mesh = procedural::icosphere(1.0, 3);
    let rays = rays();
    let caster = Caster::new(&mesh);
    let (counts, c) = sample_recording(
        &mesh,
        &caster,
        3,
        &rays,
        &SamplingParams::default(),
        &|_| {},
    );
    let ones = weighted(&mesh, &rays, &vec![1.0; rays.len()], 2);
    let as_f64 = |v: &[u32]| v.iter().map(|&x| x as f64).collect::<Vec<f64>>();
    assert_eq!(ones.face_hits, as_f64(&counts.face_hits));
    assert_eq!(ones.face_hits_odd, as_f64(&counts.face_hits_odd));
    assert_eq!(
        ones.face_hits_by_subject[2],
        as_f64(&counts.face_hits_by_subject[2])
    );
    assert!(c.rays_kept > 0);
    // Subject 1's samples weigh 0.25 s, the others 0: only subject 1 is left, scaled.
    let w: Vec<f64> = rays
        .iter()
        .map(|r| if r.subject == 1 { 0.25 } else { 0.0 })
        .collect();
    let quarter = weighted(&mesh, &rays, &w, 2);
    for f in 0..mesh.faces.len() {
        assert_eq!(
            quarter.face_hits[f],
            0.25 * counts.face_hits_by_subject[1][f] as f64
        );
        assert_eq!(quarter.face_hits_by_subject[0][f], 0.0);
    }
}

#[test]
fn weighted_sums_do_not_depend_on_the_thread_count() {
    let mesh = procedural::icosphere(1.0, 3);
    let rays = rays();
    // Weights whose sums round differently in different orders.
    let w: Vec<f64> = (0..rays.len())
        .map(|i| 0.1 + (i as f64 * 0.37).sin().abs() / 3.0)
        .collect();
    let one = weighted(&mesh, &rays, &w, 1);
    assert_eq!(one, weighted(&mesh, &rays, &w, 3));
    assert_eq!(one, weighted(&mesh, &rays, &w, 4));
    assert!(one.coverage() > 0.0);
}

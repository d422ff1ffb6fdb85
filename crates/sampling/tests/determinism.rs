//! The same seed gives bit-identical hits whatever the number of threads.

use glam::DVec3;
use meshgaze_mesh::procedural;
use meshgaze_sampling::{sample_recording, Caster, FaceHits, RunningHits, SamplingParams};

mod common;

fn run(threads: usize, seed: u64) -> FaceHits {
    let mesh = procedural::icosphere(1.0, 4);
    let caster = Caster::new(&mesh);
    let rays = common::orbit_rays(3000, 0.01, |a| DVec3::new(0.0, 0.3 * a.cos(), 0.0));
    let params = SamplingParams {
        seed,
        ..Default::default()
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| sample_recording(&mesh, &caster, 3, &rays, &params, &|_| {}).0)
}

#[test]
fn one_two_and_four_threads_agree_and_seeds_differ() {
    let a = run(1, 9);
    assert_eq!(a, run(2, 9));
    assert_eq!(a, run(4, 9));
    assert_ne!(a, run(1, 10));
    // The splits add up.
    for f in 0..a.face_hits.len() {
        assert_eq!(a.face_hits[f], a.face_hits_odd[f] + a.face_hits_even[f]);
        let by: u32 = a.face_hits_by_subject.iter().map(|s| s[f]).sum();
        assert_eq!(a.face_hits[f], by);
    }
}

/// Samples added one at a time, in reverse order, give the hits and counts of one
/// `sample_recording` over all of them: the per-sample step is the same cast.
#[test]
fn running_hits_one_sample_at_a_time_match_the_batch() {
    let mesh = procedural::icosphere(1.0, 4);
    let caster = Caster::new(&mesh);
    let rays = common::orbit_rays(800, 0.01, |a| DVec3::new(0.0, 0.3 * a.cos(), 0.0));
    let params = SamplingParams {
        seed: 4,
        ..Default::default()
    };
    let (batch, counts) = sample_recording(&mesh, &caster, 3, &rays, &params, &|_| {});
    let mut running = RunningHits::new(&mesh, &params);
    for r in rays.iter().rev() {
        running.add(&caster, r, &params);
    }
    assert_eq!(running.counts, counts);
    assert_eq!(running.hits.face_hits, batch.face_hits);
    assert_eq!(running.hits.face_hits_odd, batch.face_hits_odd);
    assert_eq!(running.hits.face_hits_even, batch.face_hits_even);
    let subjects = running.hits.face_hits_by_subject.len();
    assert_eq!(
        &running.hits.face_hits_by_subject[..],
        &batch.face_hits_by_subject[..subjects]
    );
    assert!(batch.face_hits_by_subject[subjects..]
        .iter()
        .all(|s| s.iter().all(|&h| h == 0)));
    assert!(counts.rays_kept > 0);
    assert_eq!(running.coverage(), batch.coverage());
}

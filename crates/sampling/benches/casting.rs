//! View Cone Sampling bundles cast against a finely tessellated sphere: the previous caster
//! (obvhs CWBVH, one ray at a time) against the packet caster, on the same bundles in the same
//! run, so that their ratio can be quoted.
//!
//! `cargo bench -p meshgaze-sampling --bench casting`

use std::time::Duration;

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use glam::DVec3;
use meshgaze_mesh::procedural;
use meshgaze_sampling::{
    reference::CwbvhCaster, rng::sample_rng, view_cone::bundle, Caster, Hit, SamplingParams,
};

/// Eye positions 1.5 units from a unit sphere (a viewer 1.5 m from a 2 m ball), each looking
/// at a point of it, with the default 100-ray bundles around the gaze.
fn bundles(count: u32) -> Vec<(DVec3, Vec<DVec3>)> {
    let params = SamplingParams::default();
    (0..count)
        .map(|i| {
            let a = i as f64 * 2.399_963; // golden angle
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / count as f64;
            let r = (1.0 - z * z).sqrt();
            let eye = DVec3::new(r * a.cos(), r * a.sin(), z) * 2.5;
            // Gaze at a point up to ~0.6 from the sphere's nearest point, so some bundles
            // straddle the silhouette.
            let target = eye.normalize() + DVec3::new((a * 3.1).sin(), (a * 1.7).cos(), 0.0) * 0.6;
            let mut rng = sample_rng(params.seed, 0, i);
            let mut dirs = Vec::new();
            bundle((target - eye).normalize(), &params, &mut rng, &mut dirs);
            (eye, dirs)
        })
        .collect()
}

fn casting(c: &mut Criterion) {
    // 20 * 4^7 = 327,680 faces.
    let sphere = procedural::icosphere(1.0, 7);
    let new = Caster::new(&sphere);
    let old = CwbvhCaster::new(&sphere);
    let work = bundles(500);
    let rays: usize = work.iter().map(|(_, d)| d.len()).sum();

    let mut group = c.benchmark_group("vcs_bundles_icosphere_327k");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2))
        .throughput(Throughput::Elements(rays as u64));
    group.bench_function("previous_cwbvh_single_ray", |b| {
        b.iter(|| {
            let mut hit = 0usize;
            for (eye, dirs) in &work {
                for &d in dirs {
                    hit += usize::from(old.closest_hit(*eye, d).is_some());
                }
            }
            black_box(hit)
        })
    });
    group.bench_function("packet_bundle", |b| {
        let mut hits: Vec<Option<Hit>> = Vec::new();
        b.iter(|| {
            let mut hit = 0usize;
            for (eye, dirs) in &work {
                hits.clear();
                hits.resize(dirs.len(), None);
                new.cast_bundle(*eye, dirs, &mut hits);
                hit += hits.iter().filter(|h| h.is_some()).count();
            }
            black_box(hit)
        })
    });
    group.finish();
}

criterion_group!(benches, casting);
criterion_main!(benches);

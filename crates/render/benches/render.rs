//! One 512 x 512 view (2x2 supersampled) of a 1.3 M-face icosphere, and the four-view row of
//! `render_map`, to keep the rasterizer's speed in sight.
//!
//! `cargo bench -p meshgaze-render --bench render`

use std::time::Duration;

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use meshgaze_mesh::procedural;
use meshgaze_render::{RenderParams, Renderer};

fn render(c: &mut Criterion) {
    // 20 * 4^8 = 1,310,720 faces.
    let mesh = procedural::icosphere(1.0, 8);
    let values: Vec<f32> = mesh.positions.iter().map(|p| 0.5 + 0.5 * p.x).collect();
    let renderer = Renderer::new(&mesh).expect("a valid mesh");
    let one = RenderParams {
        views: 1,
        colorbar: false,
        ..RenderParams::default()
    };
    let mut group = c.benchmark_group("render_1.3M_faces");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(15));
    group.bench_function("one_view_512", |b| {
        b.iter(|| black_box(renderer.views(&values, &one).expect("renders")))
    });
    group.bench_function("render_map_4_views_512", |b| {
        b.iter(|| {
            black_box(
                renderer
                    .render_map(&values, &RenderParams::default())
                    .expect("renders"),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);

use meshgaze_sampling::*;
use std::time::Instant;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let p = meshgaze_mesh::PreparedMesh::open(a[1].as_ref(), &Default::default()).unwrap();
    let rec = meshgaze_gaze::Recording::load(a[2].as_ref()).unwrap();
    let scene = meshgaze_gaze::Scene::load(a[3].as_ref()).unwrap();
    let rays = rec.mesh_rays(&scene, p.mesh.aabb_diagonal() as f64);
    let params = SamplingParams::default();
    let t = Instant::now();
    let mut dirs = Vec::new();
    let mut acc = 0.0;
    for s in &rays {
        let mut rng = rng::sample_rng(params.seed, s.subject, s.index);
        dirs.clear();
        view_cone::bundle(s.ray.direction, &params, &mut rng, &mut dirs);
        acc += dirs[0].x;
    }
    println!("bundle gen {:.3}s ({acc})", t.elapsed().as_secs_f64());
    let t = Instant::now();
    let c = Caster::new(&p.mesh);
    println!("build {:.3}s", t.elapsed().as_secs_f64());
    for _ in 0..3 {
        let t = Instant::now();
        let (_, s) = sample_recording(&p.mesh, &c, rec.subjects.len(), &rays, &params, &|_| {});
        let ct = t.elapsed().as_secs_f64();
        println!("cast {ct:.3}s {:.3} Mrays/s hit {:.3}", s.rays_cast as f64 / ct / 1e6, s.rays_hit as f64 / s.rays_cast as f64);
    }
}

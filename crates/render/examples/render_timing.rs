//! Times the rasterizer on a finely tessellated icosphere (20 * 4^s faces; s = 8 gives
//! 1,310,720) or on a mesh file (rendered to `OUT.mesh.png`), and writes a three-row figure of
//! the built-in demo scene for a look.
//!
//! `cargo run --release -p meshgaze-render --example render_timing [-- SUBDIVISIONS|MESH [OUT.png]]`

use std::path::PathBuf;
use std::time::Instant;

use meshgaze_mesh::procedural;
use meshgaze_render::{save_png, RenderParams, Renderer};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    // The first argument is either a subdivision level or a mesh file.
    let first = args.next().unwrap_or_else(|| "8".into());
    let (subdivisions, mesh_file) = match first.parse::<u32>() {
        Ok(s) => (s, None),
        Err(_) => (0, Some(PathBuf::from(first))),
    };
    let out = PathBuf::from(args.next().unwrap_or_else(|| "render_timing.png".into()));

    let t = Instant::now();
    let (mesh, label) = match &mesh_file {
        Some(path) => {
            let (mesh, _) = meshgaze_mesh::io::load(path, &Default::default())?;
            (mesh, path.display().to_string())
        }
        None => (
            procedural::icosphere(1.0, subdivisions),
            format!("icosphere({subdivisions})"),
        ),
    };
    // A smooth pattern over the bounding box, so that shading and colour both show.
    let (lo, hi) = mesh.aabb();
    let values: Vec<f32> = mesh
        .positions
        .iter()
        .map(|p| {
            let q = (*p - lo) / (hi - lo).max(glam::Vec3::splat(1e-12));
            0.5 + 0.5 * (9.0 * q.x).sin() * (6.0 * q.y).cos()
        })
        .collect();
    println!(
        "{label}: {} faces, {} vertices, built in {:.2} s",
        mesh.face_count(),
        mesh.vertex_count(),
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let renderer = Renderer::new(&mesh)?;
    println!("prepare (normals): {:.3} s", t.elapsed().as_secs_f64());
    let one = RenderParams {
        views: 1,
        colorbar: false,
        ..RenderParams::default()
    };
    for (name, params) in [
        ("1 view 512 px, 2x2 supersampled", one.clone()),
        (
            "1 view 512 px, no supersampling",
            RenderParams {
                supersample: 1,
                ..one.clone()
            },
        ),
        ("render_map: 4 views 512 px + bar", RenderParams::default()),
    ] {
        // Best of three.
        let best = (0..3)
            .map(|_| {
                let t = Instant::now();
                let img = renderer.render_map(&values, &params)?;
                std::hint::black_box(img);
                Ok(t.elapsed().as_secs_f64())
            })
            .collect::<Result<Vec<f64>, meshgaze_render::RenderError>>()?
            .into_iter()
            .fold(f64::INFINITY, f64::min);
        println!("{name}: {best:.3} s");
    }

    if mesh_file.is_some() {
        let path = out.with_extension("mesh.png");
        save_png(
            &path,
            &renderer.render_map(&values, &RenderParams::default())?,
        )?;
        println!("wrote {}", path.display());
    }

    // A figure of the demo scene: three maps, four views each.
    let scene = procedural::demo_scene();
    let c = scene.aabb();
    let centre = (c.0 + c.1) * 0.5;
    let near = |target: glam::Vec3, sigma: f32| -> Vec<f32> {
        scene
            .positions
            .iter()
            .map(|p| (-(p.distance_squared(target)) / (2.0 * sigma * sigma)).exp())
            .collect()
    };
    let truth = near(glam::Vec3::new(-0.2, -0.1, 0.55), 0.12);
    let height: Vec<f32> = scene
        .positions
        .iter()
        .map(|p| ((p.z - c.0.z) / (c.1.z - c.0.z)).clamp(0.0, 1.0))
        .collect();
    let side = near(centre + glam::Vec3::new(0.3, -0.3, 0.0), 0.25);
    let params = RenderParams {
        up: meshgaze_render::UpAxis::Z,
        ..RenderParams::default()
    };
    let t = Instant::now();
    let fig = Renderer::new(&scene)?.figure(
        &[
            ("truth", &truth),
            ("height", &height),
            ("SRS + Euclidean", &side),
        ],
        &params,
    )?;
    println!(
        "demo scene figure ({} faces, 3 x 4 views): {:.3} s, {} x {} px",
        scene.face_count(),
        t.elapsed().as_secs_f64(),
        fig.width(),
        fig.height()
    );
    save_png(&out, &fig)?;
    println!("wrote {}", out.display());
    Ok(())
}

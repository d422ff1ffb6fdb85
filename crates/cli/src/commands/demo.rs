//! `meshgaze demo`: the whole acquisition on a built-in procedural scene, no input needed.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use meshgaze_export::{write_ply, PlyMesh};
use meshgaze_mesh::{procedural, LoadReport, PreparedMesh};
use meshgaze_sampling::{acquire, Caster, Strategy};
use serde_json::json;

use super::common::{output_dir, provenance, secs, write_hits, SamplingArgs};
use super::simulate::{run_simulation, write_simulation, SimulatorArgs};
use crate::progress;

#[derive(clap::Args)]
pub struct Args {
    /// Output folder.
    #[arg(long, default_value = "meshgaze-demo")]
    out: PathBuf,
    #[command(flatten)]
    sim: SimulatorArgs,
    /// Sampling flags; `--seed` seeds the simulation too.
    #[command(flatten)]
    sampling: SamplingArgs,
}

pub fn run(args: Args) -> Result<()> {
    let start = Instant::now();
    let mut sim_params = args.sim.params(args.sampling.seed)?;
    if args.sim.up_axis.is_none() {
        // The procedural scene is built z up.
        sim_params.up_axis = meshgaze_gaze::UpAxis::Z;
    }
    let mesh = procedural::demo_scene();
    let load = LoadReport {
        format: "procedural".into(),
        vertices: mesh.positions.len(),
        faces: mesh.faces.len(),
        source_faces: mesh.faces.len(),
        ..Default::default()
    };
    let prepared = PreparedMesh::new(mesh, load, false);
    let mesh = &prepared.mesh;
    let t = &prepared.report.topology;
    println!(
        "demo scene: {} vertices, {} faces, {} components (bumpy sphere, 4 thin towers, base, two plates 0.01 apart)",
        mesh.positions.len(),
        mesh.faces.len(),
        t.components
    );
    let out = output_dir(&args.out)?;
    let positions: Vec<[f32; 3]> = mesh.positions.iter().map(|p| p.to_array()).collect();
    write_ply(
        &out.file("demo_scene.ply"),
        &PlyMesh {
            positions: &positions,
            faces: &mesh.faces,
            colors: None,
            quality: None,
            comments: &["meshgaze built-in demo scene (z up)".to_string()],
        },
    )?;

    let t_sim = Instant::now();
    let sim = run_simulation(mesh, None, &sim_params)?;
    let sim_s = secs(t_sim);
    write_simulation(out.path(), &sim, &sim_params, provenance())?;

    let t_bvh = Instant::now();
    let caster = Caster::new(mesh);
    let bvh_s = secs(t_bvh);

    let mut rows = Vec::new();
    for strategy in [Strategy::Vcs, Strategy::Srs] {
        let params = args.sampling.params(strategy)?;
        let name = format!("{strategy:?}").to_lowercase();
        let t = Instant::now();
        let bar = progress::bar(sim.recording.samples.len() as u64, &name);
        let (hits, summary) = acquire(mesh, &caster, &sim.recording, &sim.scene, &params, &|n| {
            bar.inc(n)
        });
        bar.finish_and_clear();
        let cast_s = secs(t);
        let dir = out.file(&name);
        std::fs::create_dir_all(&dir)?;
        let mut extra = provenance();
        if let serde_json::Value::Object(m) = &mut extra {
            m.insert(
                "mesh".into(),
                json!({ "path": "demo_scene.ply", "report": prepared.report }),
            );
            m.insert("gaze".into(), json!("recording.csv"));
            m.insert(
                "scene".into(),
                json!({ "path": "scene.toml", "values": sim.scene }),
            );
            m.insert(
                "timings_s".into(),
                json!({ "bvh_build": bvh_s, "cast": cast_s }),
            );
        }
        write_hits(&dir, &hits, &summary, &sim.recording.subjects, extra)?;
        rows.push((name, summary, cast_s));
    }
    let dir = out.commit()?;

    println!(
        "simulated {} observers x {} s at {} Hz in {:.2} s; BVH built in {:.3} s\n",
        sim_params.observers, sim_params.duration_s, sim_params.rate_hz, sim_s, bvh_s
    );
    println!(
        "| strategy | samples | valid | rays cast | rays kept | faces hit | coverage | cast time |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, s, cast_s) in &rows {
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.2}% | {:.2} s |",
            name.to_uppercase(),
            s.samples_total,
            s.samples_valid,
            s.rays_cast,
            s.rays_kept,
            (s.coverage * s.faces as f64).round() as u64,
            100.0 * s.coverage,
            cast_s
        );
    }
    if let [(_, vcs, _), (_, srs, _)] = &rows[..] {
        if srs.coverage > 0.0 {
            println!(
                "\nVCS / SRS coverage ratio: {:.2}x",
                vcs.coverage / srs.coverage
            );
        }
    }
    println!("\nwrote {} in {:.1} s", dir.display(), secs(start));
    Ok(())
}

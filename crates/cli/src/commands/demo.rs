//! `meshgaze demo`: the whole acquisition on a built-in procedural scene, no input needed.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Result;
use meshgaze_export::{read_npy_f32, write_mesh_ply};
use meshgaze_mesh::{procedural, LoadReport, PreparedMesh};
use meshgaze_pipeline::compare::compare_table;
use meshgaze_pipeline::simulation::{run_simulation, write_simulation};
use meshgaze_pipeline::{CompareRow, Inputs, Sampled, SamplingSources};
use meshgaze_render::RenderParams;
use meshgaze_sampling::Strategy;
use meshgaze_study::ablation::MeshMaps;
use meshgaze_study::qualitative;

use crate::args::{output_dir, secs, GtArgs, SamplingArgs, SimulatorArgs};
use crate::progress::{Bars, Stages};
use crate::steps::{compare, sample_strategies};

#[derive(clap::Args)]
pub struct Args {
    /// Output folder; an existing one must be empty or hold a previous demo (which is replaced).
    #[arg(long, default_value = "meshgaze-demo")]
    out: PathBuf,
    /// Replace an existing output folder whole.
    #[arg(long)]
    force: bool,
    #[command(flatten)]
    sim: SimulatorArgs,
    /// Sampling flags; `--seed` seeds the simulation too.
    #[command(flatten)]
    sampling: SamplingArgs,
    #[command(flatten)]
    gt: GtArgs,
    /// Random subject halves for the split-half consistency.
    #[arg(long, default_value_t = 3)]
    splits: usize,
}

pub fn run(args: Args) -> Result<()> {
    // === Scene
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
    // A rerun of the demo replaces its own previous output; any other folder needs --force.
    let previous_demo = args.out.join("demo_scene.ply").is_file();
    let out = output_dir(&args.out, args.force || previous_demo)?;
    write_mesh_ply(
        &out.file("demo_scene.ply"),
        mesh,
        None,
        None,
        &["meshgaze built-in demo scene (z up)".to_string()],
    )?;

    // === Simulate, sample, build the ground truths and the figure
    let t_sim = Instant::now();
    let sim = run_simulation(mesh, None, &sim_params, &Bars::default())?;
    let sim_s = secs(t_sim);
    let sim_truth = sim.truth.clone();
    write_simulation(out.path(), &sim, &sim_params, None)?;

    let inputs = Inputs {
        prepared,
        recording: sim.recording,
        scene: sim.scene,
        load_s: 0.0,
        fixations: None,
        weights: None,
        gaze_check: None,
    };
    let t_cast = Instant::now();
    let sampled = sample_strategies(
        out.path(),
        &inputs,
        &args.sampling,
        &[Strategy::Vcs, Strategy::Srs],
        &SamplingSources {
            mesh: Path::new("demo_scene.ply"),
            gaze: Path::new("recording.csv"),
            scene: Some(Path::new("scene.toml")),
            recording_hash: meshgaze_pipeline::run::file_hash(&out.file("recording.csv")),
        },
        false,
    )?;
    let cast_s = secs(t_cast);
    let t_gt = Instant::now();
    let seed = args.sampling.seed.unwrap_or(0);
    let rows = compare(out.path(), &inputs, &sampled, &args.gt, args.splits, seed)?;
    let gt_s = secs(t_gt);
    let t_fig = Instant::now();
    let figure = out.file("figure.png");
    demo_figure(
        &inputs.prepared.mesh,
        &sim_truth,
        out.path(),
        &args.gt,
        &figure,
    )?;
    let fig_s = secs(t_fig);
    let dir = out.commit()?;
    print_report(
        &sim_params,
        &sampled,
        &rows,
        &dir,
        [sim_s, cast_s, gt_s, fig_s],
    );
    let mut stages = Stages::since(start);
    for (name, s) in [
        ("simulation", sim_s),
        ("sampling", cast_s),
        ("ground truths", gt_s),
        ("figure", fig_s),
    ] {
        stages.add(name, s);
    }
    println!("\nwrote {}; {}", dir.display(), stages.summary());
    Ok(())
}

/// The demo's terminal report: stage times, the sampling table, the comparison, the outputs.
/// `times` holds the seconds spent simulating, casting, building the maps and rendering.
fn print_report(
    sim_params: &meshgaze_simulate::SimulatorParams,
    sampled: &[Sampled],
    rows: &[CompareRow],
    dir: &Path,
    times: [f64; 4],
) {
    let [sim_s, cast_s, gt_s, fig_s] = times;
    println!(
        "\nsimulated {} observers x {} s at {} Hz in {:.2} s; sampled both strategies in {:.2} s; built six ground truths with their consistency in {:.1} s\n",
        sim_params.observers, sim_params.duration_s, sim_params.rate_hz, sim_s, cast_s, gt_s
    );
    println!("| strategy | samples | valid | rays cast | rays kept | faces hit | coverage |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for s in sampled.iter().map(|s| &s.summary) {
        println!(
            "| {} | {} | {} | {} | {} | {} | {:.2}% |",
            format!("{:?}", s.strategy).to_uppercase(),
            s.samples_total,
            s.samples_valid,
            s.rays_cast,
            s.rays_kept,
            (s.coverage * s.faces as f64).round() as u64,
            100.0 * s.coverage,
        );
    }
    if let [vcs, srs] = sampled {
        if srs.summary.coverage > 0.0 {
            println!(
                "\nVCS / SRS coverage ratio: {:.2}x\n",
                vcs.summary.coverage / srs.summary.coverage
            );
        }
    }
    print!("{}", compare_table(rows));
    println!(
        "\nground truths: {0}/vcs_hcd/saliency.ply (VCS + HCD), {0}/srs_euclidean/saliency.ply (SRS + Euclidean)",
        dir.display()
    );
    println!(
        "figure: {}/figure.png (truth, SRS + Euclidean, VCS + HCD; rendered in {fig_s:.1} s)",
        dir.display()
    );
}

/// The paper-style figure of the demo: the simulator's truth, SRS + Euclidean and VCS + HCD,
/// one row each, four views around the scene's z axis.
fn demo_figure(
    mesh: &meshgaze_mesh::Mesh,
    truth: &[f32],
    dir: &std::path::Path,
    gt: &GtArgs,
    png: &std::path::Path,
) -> Result<()> {
    let truth =
        meshgaze_map::normalize_min_max(&truth.iter().map(|&v| v as f64).collect::<Vec<_>>());
    let read = |name: &str| read_npy_f32(&dir.join(name).join("vertex_saliency.npy"));
    let maps = MeshMaps {
        truth_width: 0.0,
        truth,
        pipelines: vec![
            ("srs_euclidean".into(), read("srs_euclidean")?),
            ("vcs_hcd".into(), read("vcs_hcd")?),
        ],
    };
    let params = RenderParams {
        size: 320,
        up: meshgaze_gaze::UpAxis::Z,
        ..Default::default()
    }
    .with_map(&gt.map()?);
    qualitative(mesh, &maps, &params, png)?;
    Ok(())
}

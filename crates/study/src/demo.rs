//! The built-in demo (`meshgaze demo`): a procedural scene (bumpy sphere, thin towers, a base,
//! two plates 0.01 apart), simulated observers, both strategies cast once, the six pipelines
//! with their consistency, and the paper-style figure, all written into one staging folder.

use std::path::Path;
use std::time::Instant;

use meshgaze_diffusion::{DiffusionParams, Method};
use meshgaze_export::{read_npy_f32, write_mesh_ply, OutputDir};
use meshgaze_map::MapParams;
use meshgaze_mesh::{procedural, Mesh, PreparedMesh};
use meshgaze_pipeline::compare::{compare_table, sampling_table};
use meshgaze_pipeline::simulation::{run_simulation, write_simulation};
use meshgaze_pipeline::{CompareRow, Inputs, Progress, Sampled, SamplingSources};
use meshgaze_render::RenderParams;
use meshgaze_sampling::{SamplingParams, SamplingSummary, Strategy};
use meshgaze_simulate::SimulatorParams;

use crate::ablation::MeshMaps;
use crate::qualitative;

/// The demo's parameters: the simulator's, and the sampling, diffusion and map parameters of
/// every pipeline (each strategy and method replaces theirs).
pub struct DemoParams {
    pub simulator: SimulatorParams,
    pub sampling: SamplingParams,
    pub diffusion: DiffusionParams,
    pub map: MapParams,
    /// Random subject halves for the split-half consistency, and their seed.
    pub splits: usize,
    pub seed: u64,
}

/// What the demo built, and the seconds spent simulating, casting, building the maps and
/// rendering.
pub struct Demo {
    pub prepared: PreparedMesh,
    pub sampled: Vec<Sampled>,
    pub rows: Vec<CompareRow>,
    pub times: [f64; 4],
}

impl Demo {
    /// The demo's terminal report: stage times, the sampling table, the comparison, where the
    /// outputs are (`dir`, the committed folder).
    pub fn describe(&self, simulator: &SimulatorParams, dir: &Path) -> String {
        let [sim_s, cast_s, gt_s, fig_s] = self.times;
        let mut s = format!(
            "\nsimulated {} observers x {} s at {} Hz in {:.2} s; sampled both strategies in {:.2} s; built six ground truths with their consistency in {:.1} s\n\n",
            simulator.observers, simulator.duration_s, simulator.rate_hz, sim_s, cast_s, gt_s
        );
        let summaries: Vec<&SamplingSummary> = self.sampled.iter().map(|s| &s.summary).collect();
        s += &sampling_table(&summaries);
        if let [vcs, srs] = &self.sampled[..] {
            if srs.summary.coverage > 0.0 {
                s += &format!(
                    "\nVCS / SRS coverage ratio: {:.2}x\n\n",
                    vcs.summary.coverage / srs.summary.coverage
                );
            }
        }
        s += &compare_table(&self.rows);
        s += &format!(
            "\nground truths: {0}/vcs_hcd/saliency.ply (VCS + HCD), {0}/srs_euclidean/saliency.ply (SRS + Euclidean)\n",
            dir.display()
        );
        s += &format!(
            "figure: {}/figure.png (truth, SRS + Euclidean, VCS + HCD; rendered in {fig_s:.1} s)\n",
            dir.display()
        );
        s
    }
}

/// The demo scene, prepared.
pub fn scene() -> PreparedMesh {
    PreparedMesh::procedural(procedural::demo_scene())
}

fn secs(t: Instant) -> f64 {
    t.elapsed().as_secs_f64()
}

/// Runs the demo on `prepared` (the [`scene`]) into `out` (staged, not committed); `checked`
/// sees each cast's summary (its alignment report).
pub fn run_demo(
    out: &OutputDir,
    prepared: PreparedMesh,
    params: &DemoParams,
    progress: &dyn Progress,
    checked: &mut dyn FnMut(&SamplingSummary) -> anyhow::Result<()>,
) -> anyhow::Result<Demo> {
    write_mesh_ply(
        &out.file("demo_scene.ply"),
        &prepared.mesh,
        None,
        None,
        &["meshgaze built-in demo scene (z up)".to_string()],
    )?;
    // === Simulate
    let t = Instant::now();
    let sim = run_simulation(&prepared.mesh, None, &params.simulator, progress)?;
    let sim_s = secs(t);
    let sim_truth = sim.truth.clone();
    write_simulation(out.path(), &sim, &params.simulator, None)?;
    let inputs = Inputs {
        prepared,
        recording: sim.recording,
        scene: sim.scene,
        load_s: 0.0,
        fixations: None,
        weights: None,
        gaze_check: None,
    };
    // === Sample
    let t = Instant::now();
    let strategy = |strategy| SamplingParams {
        strategy,
        ..params.sampling.clone()
    };
    let sources = SamplingSources {
        mesh: Path::new("demo_scene.ply"),
        gaze: Path::new("recording.csv"),
        scene: Some(Path::new("scene.toml")),
        recording_hash: meshgaze_pipeline::run::file_hash(&out.file("recording.csv")),
    };
    let sampled = meshgaze_pipeline::sample_strategies(
        out.path(),
        &inputs,
        vec![strategy(Strategy::Vcs), strategy(Strategy::Srs)],
        &strategy(Strategy::default()),
        &sources,
        progress,
        checked,
    )?;
    let cast_s = secs(t);
    // === The six pipelines
    let t = Instant::now();
    let diffusion = |method: Method| {
        Ok(DiffusionParams {
            method,
            ..params.diffusion.clone()
        })
    };
    let plan = meshgaze_pipeline::ComparePlan {
        diffusion: &diffusion,
        map: &params.map,
        splits: params.splits,
        seed: params.seed,
    };
    let rows = meshgaze_pipeline::compare(out.path(), &inputs.prepared, &sampled, &plan, progress)?;
    let gt_s = secs(t);
    // === Figure
    let t = Instant::now();
    demo_figure(
        &inputs.prepared.mesh,
        &sim_truth,
        out.path(),
        &params.map,
        &out.file("figure.png"),
    )?;
    Ok(Demo {
        prepared: inputs.prepared,
        sampled,
        rows,
        times: [sim_s, cast_s, gt_s, secs(t)],
    })
}

/// The paper-style figure of the demo: the simulator's truth, SRS + Euclidean and VCS + HCD,
/// one row each, four views around the scene's z axis.
fn demo_figure(
    mesh: &Mesh,
    truth: &[f32],
    dir: &std::path::Path,
    map: &MapParams,
    png: &std::path::Path,
) -> anyhow::Result<()> {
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
    .with_map(map);
    qualitative(mesh, &maps, &params, png)?;
    Ok(())
}

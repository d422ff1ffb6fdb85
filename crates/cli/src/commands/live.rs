//! `meshgaze live`: gaze samples cast as they arrive (meshgaze-live), with snapshots that hold
//! the recording and the files of `meshgaze sample`.

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Result};
use meshgaze_gaze::Scene;
use meshgaze_live::{Part, Routes, StimulusMesh};
use meshgaze_mesh::io::LoadOptions;
use meshgaze_sampling::{Caster, SamplingParams};

use crate::args::{MeshArgs, SamplingArgs, SessionMeshArgs, StrategyArg};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub mesh: SessionMeshArgs,
    /// Scene file (TOML): how the mesh was shown; its `[stimuli.NAME]` sections give each
    /// stimulus's mesh.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// View Cone Sampling (100 rays per sample) or Single Ray Sampling.
    #[arg(long, value_enum, default_value = "vcs")]
    pub strategy: StrategyArg,
    #[command(flatten)]
    pub sampling: SamplingArgs,
    /// UDP port, or address:port, to receive samples on (0: any free port).
    #[arg(long, default_value = "9870")]
    pub listen: String,
    /// HTTP port: status, snapshot and stop commands, and the WebSocket source at /ws
    /// (0: any free port).
    #[arg(long, default_value_t = 9871)]
    pub ws_port: u16,
    /// Pull samples from the LSL string stream of this name (needs liblsl: `pip install pylsl`).
    #[arg(long, value_name = "STREAM")]
    pub lsl: Option<String>,
    /// Address to listen on. Anything but loopback accepts samples from other machines.
    #[arg(long, default_value = "127.0.0.1")]
    pub host: IpAddr,
    /// Output folder: snapshot-NNNNNN/ folders and `latest`, a link to the newest.
    #[arg(long)]
    pub out: PathBuf,
    /// Write a snapshot every this many seconds (0: only on request and on exit).
    #[arg(long, default_value_t = 10.0, value_name = "SECS")]
    pub snapshot_every: f64,
}

/// The UDP address of `--listen`: a port on `--host`, or a whole address.
fn udp_address(listen: &str, host: IpAddr) -> Result<SocketAddr> {
    if let Ok(port) = listen.parse::<u16>() {
        return Ok(SocketAddr::new(host, port));
    }
    match listen.parse::<SocketAddr>() {
        Ok(a) => Ok(a),
        Err(_) => bail!("--listen {listen:?}: give a port or an address:port"),
    }
}

/// Loads a mesh and builds its BVH.
fn stimulus_mesh(
    path: &Path,
    args: &Args,
    scene: Scene,
    scene_path: Option<&Path>,
) -> Result<Arc<StimulusMesh>> {
    let prepared = MeshArgs {
        mesh: path.to_path_buf(),
        load: args.mesh.load.clone(),
    }
    .open()?;
    let caster = Caster::new(&prepared.mesh);
    Ok(Arc::new(StimulusMesh {
        mesh_path: path.to_path_buf(),
        load: LoadOptions {
            weld_tolerance: args.mesh.load.weld,
            keep_orientation: args.mesh.load.keep_orientation,
        },
        prepared,
        caster,
        scene,
        scene_path: scene_path.map(Path::to_path_buf),
    }))
}

/// Where each sample goes: `--mesh` for samples without a stimulus (and for every stimulus
/// when the scene has no sections), each `[stimuli.NAME]` section's mesh (or `--mesh`) for
/// its stimulus, as `meshgaze sample` splits a session.
fn routes(args: &Args) -> Result<Routes> {
    let scene_path = args.scene.as_deref();
    let scene = match scene_path {
        Some(p) => Scene::load(p)?,
        None => Scene::default(),
    };
    let default = match &args.mesh.mesh {
        Some(p) => Some(stimulus_mesh(p, args, scene.clone(), scene_path)?),
        None => None,
    };
    let mut stimuli = BTreeMap::new();
    for name in scene.stimuli.keys() {
        let (s, section_mesh) = scene
            .for_stimulus(name)
            .map_err(|m| anyhow::anyhow!("stimulus {name:?}: {m}"))?;
        let Some(path) = section_mesh.or_else(|| args.mesh.mesh.clone()) else {
            bail!("stimulus {name:?}: its [stimuli.{name}] section has no `mesh` (and no --mesh was given)");
        };
        stimuli.insert(name.clone(), stimulus_mesh(&path, args, s, scene_path)?);
    }
    if default.is_none() && stimuli.is_empty() {
        bail!("no mesh to cast against: give --mesh, or a --scene with [stimuli.NAME] sections");
    }
    Ok(Routes {
        any_stimulus_to_default: scene.stimuli.is_empty(),
        default,
        stimuli,
    })
}

/// Writes a part's files as `meshgaze sample` does: hits, visibility masks, `summary.json`.
struct SampleFiles;

impl meshgaze_live::SnapshotWriter for SampleFiles {
    fn write_part(
        &self,
        dir: &Path,
        part: &Part,
        params: &SamplingParams,
        recording: &Path,
    ) -> Result<()> {
        let m = &part.mesh;
        let folder = meshgaze_pipeline::run::HitsFolder {
            prepared: &m.prepared,
            caster: &m.caster,
            recording: &part.recording,
            scene: &m.scene,
            params,
            mesh_path: &m.mesh_path,
            gaze_path: recording,
            scene_path: m.scene_path.as_deref(),
        };
        let hits = meshgaze_pipeline::Hits::Counts(part.running.hits.clone());
        folder.write(dir, &hits, &part.summary(params))
    }
}

pub fn run(args: Args) -> Result<()> {
    args.sampling.check_for(args.strategy.into())?;
    let params = args.sampling.params(args.strategy.into())?;
    if !(args.snapshot_every.is_finite() && args.snapshot_every >= 0.0) {
        bail!("--snapshot-every must be a number of seconds >= 0");
    }
    let config = meshgaze_live::Config {
        params,
        routes: routes(&args)?,
        udp: Some(udp_address(&args.listen, args.host)?),
        http: Some(SocketAddr::new(args.host, args.ws_port)),
        lsl: args.lsl.clone(),
        out: args.out.clone(),
        snapshot_every: (args.snapshot_every > 0.0)
            .then(|| Duration::from_secs_f64(args.snapshot_every)),
        writer: Box::new(SampleFiles),
    };
    let running = meshgaze_live::start(config)?;
    if let Some(a) = running.udp {
        println!("udp on {a}");
    }
    if let Some(a) = running.http {
        println!(
            "http on http://{a} (the live viewer; GET /status, POST /snapshot, POST /stop, WebSocket /ws)"
        );
    }
    if let Some(name) = &args.lsl {
        println!("lsl inlet on stream {name:?}");
    }
    println!("writing snapshots to {} (Ctrl-C stops)", args.out.display());
    let status = running.wait()?;
    println!(
        "stopped: {} samples accepted, {} without a mesh, {} malformed messages{}; {} snapshots, the last {}",
        status.accepted,
        status.unrouted,
        status.malformed.values().sum::<u64>(),
        if status.malformed.is_empty() {
            String::new()
        } else {
            format!(" ({:?})", status.malformed)
        },
        status.snapshots,
        status
            .last_snapshot
            .as_deref()
            .map_or("none".into(), |p| p.display().to_string())
    );
    for p in &status.parts {
        println!(
            "{}: {} samples of {} subjects, {} rays kept, coverage {:.2}%",
            p.stimulus.as_deref().unwrap_or("(no stimulus)"),
            p.samples,
            p.subjects.len(),
            p.rays_kept,
            100.0 * p.coverage
        );
        for w in &p.warnings {
            eprintln!("warning: {w}");
        }
    }
    Ok(())
}

//! `meshgaze live`: gaze samples cast as they arrive (meshgaze-live), with snapshots that hold
//! the recording and the files of `meshgaze sample`.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Result};

use crate::args::{SamplingArgs, SessionMeshArgs, StrategyArg};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    mesh: SessionMeshArgs,
    /// Scene file (TOML): how the mesh was shown; its `[stimuli.NAME]` sections give each
    /// stimulus's mesh.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// View Cone Sampling (100 rays per sample) or Single Ray Sampling.
    #[arg(long, value_enum, default_value = "vcs")]
    strategy: StrategyArg,
    #[command(flatten)]
    sampling: SamplingArgs,
    /// UDP port, or address:port, to receive samples on (0: any free port).
    #[arg(long, default_value = "9870")]
    listen: String,
    /// HTTP port: status, snapshot and stop commands, and the WebSocket source at /ws
    /// (0: any free port).
    #[arg(long, default_value_t = 9871)]
    ws_port: u16,
    /// Pull samples from the LSL string stream of this name (needs liblsl: `pip install pylsl`).
    #[arg(long, value_name = "STREAM")]
    lsl: Option<String>,
    /// Address to listen on. Anything but loopback accepts samples from other machines.
    #[arg(long, default_value = "127.0.0.1")]
    host: IpAddr,
    /// Output folder: snapshot-NNNNNN/ folders and `latest`, a link to the newest.
    #[arg(long)]
    out: PathBuf,
    /// Write a snapshot every this many seconds (0: only on request and on exit).
    #[arg(long, default_value_t = 10.0, value_name = "SECS")]
    snapshot_every: f64,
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

pub fn run(args: Args) -> Result<()> {
    args.sampling.check_for(args.strategy.into())?;
    let params = args.sampling.params(args.strategy.into())?;
    if !(args.snapshot_every.is_finite() && args.snapshot_every >= 0.0) {
        bail!("--snapshot-every must be a number of seconds >= 0");
    }
    let config = meshgaze_live::Config {
        params,
        routes: meshgaze_live::stimuli::routes(
            args.mesh.mesh.as_deref(),
            &args.mesh.load.options(),
            args.scene.as_deref(),
        )?,
        udp: Some(udp_address(&args.listen, args.host)?),
        http: Some(SocketAddr::new(args.host, args.ws_port)),
        lsl: args.lsl.clone(),
        out: args.out.clone(),
        snapshot_every: (args.snapshot_every > 0.0)
            .then(|| Duration::from_secs_f64(args.snapshot_every)),
        writer: Box::new(meshgaze_live::stimuli::SampleFiles),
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
    print!("{}", status.describe());
    for w in status.parts.iter().flat_map(|p| &p.warnings) {
        eprintln!("warning: {w}");
    }
    Ok(())
}

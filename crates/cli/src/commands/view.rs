//! `meshgaze view`: serves the browser viewer (meshgaze-web) for output folders, or for a mesh
//! and its maps, on 127.0.0.1 unless `--host` says otherwise.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;

use anyhow::{bail, Result};
use meshgaze_web::{start_viewer, Catalog};

#[derive(clap::Args)]
pub struct Args {
    /// Output folders of `run`, `diffuse`, `run --compare`, `demo` or `study ablation` (or
    /// folders holding several); every run found is listed, and nothing else is served.
    #[arg(value_name = "PATH")]
    paths: Vec<PathBuf>,
    /// A mesh file to show `--map` files on, instead of output folders.
    #[arg(long, requires = "maps", conflicts_with = "paths")]
    mesh: Option<PathBuf>,
    /// A map (.npy, or text with one value per line), per vertex or per face of `--mesh`.
    #[arg(long = "map", value_name = "NPY", requires = "mesh")]
    maps: Vec<PathBuf>,
    /// The up axis of `--mesh`, for the first camera (runs take it from their scene).
    #[arg(long, default_value = "y", value_parser = ["y", "z"])]
    up: String,
    /// Port to listen on (0: any free port).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Address to listen on. Anything but loopback lets other machines read the served maps.
    #[arg(long, default_value = "127.0.0.1")]
    host: IpAddr,
}

pub fn run(a: Args) -> Result<()> {
    let catalog = match &a.mesh {
        Some(mesh) => Catalog::from_maps(mesh, &a.maps, a.up.starts_with('z'))?,
        None if a.paths.is_empty() => bail!("give output folders, or --mesh with --map"),
        None => Catalog::scan(&a.paths)?,
    };
    for w in &catalog.warnings {
        eprintln!("warning: {w}");
    }
    let (runs, maps) = (catalog.runs.len(), catalog.maps.len());
    let server = start_viewer(catalog, SocketAddr::new(a.host, a.port))?;
    println!(
        "serving {runs} runs ({maps} maps) on http://{} (Ctrl-C stops)",
        server.addr()
    );
    server.wait()?;
    Ok(())
}

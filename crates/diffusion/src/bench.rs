//! Hooks for the benchmarks in `examples/`: the heat mode with the time of each of its phases.
//! Not part of the stable interface.

use meshgaze_mesh::{Mesh, Topology};

use crate::heat::{diffuse_with_options, HeatOptions};
pub use crate::timing::{peak_mib, process_cpu_secs, Phase};
use crate::DiffusionParams;

/// The heat mode of [`crate::diffuse`] (same arguments and result, `params.method` and
/// `params.hcd_mode` aside) with the time of each phase.
pub fn heat_diffuse_phases(
    mesh: &Mesh,
    topology: &Topology,
    face_hits: &[f64],
    params: &DiffusionParams,
) -> (Vec<f64>, Vec<Phase>) {
    let mut phases = Vec::new();
    let sigma_length = params.sigma * mesh.aabb_diagonal() as f64;
    let options = HeatOptions::fitted(params.heat_steps);
    let out = diffuse_with_options(
        mesh,
        topology,
        face_hits,
        sigma_length,
        options,
        Some(&mut phases),
        &|_, _| {},
    );
    (out, phases)
}

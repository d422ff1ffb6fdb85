//! Diffusion: the fourth stage of the pipeline. Per-face gaze density S_raw (Eq. 8) is spread
//! over the surface by a Gaussian kernel (Eq. 9): along the surface for HCD (truncated geodesics,
//! `geodesic.rs`, or the heat method, `heat/`), through space for the Euclidean baseline
//! (`euclidean.rs`), or not at all (Direct). [`diffuse`] chooses by [`DiffusionParams`].

#[doc(hidden)]
pub mod bench;
mod euclidean;
mod geodesic;
mod heat;
mod kernel;
mod lanes;
mod params;
#[doc(hidden)]
pub mod reference;
mod sparse;
#[cfg(test)]
mod test_support;

pub use params::{DiffusionParams, HcdMode, Method};

use meshgaze_mesh::{Mesh, Topology};

/// Step 3 of the GT pipeline: S_diff per face from S_raw per face (hit counts). `mesh` is in its
/// own units; `sigma` and the cut-off are taken as fractions of its AABB diagonal (step 1).
pub fn diffuse(
    mesh: &Mesh,
    topology: &Topology,
    face_hits: &[f64],
    params: &DiffusionParams,
) -> Vec<f64> {
    let diag = mesh.aabb_diagonal() as f64;
    let sigma = params.sigma * diag;
    let cutoff = params.cutoff_sigmas * sigma;
    match params.method {
        Method::Direct => face_hits.to_vec(),
        Method::Euclidean => euclidean::euclidean_diffuse(mesh, face_hits, sigma, cutoff),
        Method::Hcd => match params.hcd_mode {
            HcdMode::Geodesic => geodesic::geodesic_diffuse(
                mesh,
                topology,
                face_hits,
                sigma,
                cutoff,
                params.merge_radius_sigmas * sigma,
            ),
            HcdMode::Heat => {
                let options = heat::HeatOptions::fitted(params.heat_steps);
                heat::diffuse_with_options(mesh, topology, face_hits, sigma, options, None)
            }
        },
    }
}

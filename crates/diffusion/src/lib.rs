//! Diffusion: the fourth stage of the pipeline. Per-face gaze density S_raw (Eq. 8) is spread
//! over the surface by a Gaussian kernel (Eq. 9): along the surface for HCD (truncated geodesics,
//! `geodesic.rs`, or the heat method, `heat/`), through space for the Euclidean baseline
//! (`euclidean.rs`), or not at all (Direct). [`diffuse`] chooses by [`DiffusionParams`].

#[doc(hidden)]
pub mod bench;
mod euclidean;
mod face_graph;
mod geodesic;
mod heat;
mod kernel;
mod nearest_seeds;
mod params;
#[doc(hidden)]
pub mod reference;
mod sparse;
#[cfg(test)]
mod test_support;
mod timing;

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
    diffuse_with_progress(mesh, topology, face_hits, params, &|_, _| {})
}

/// [`diffuse`], calling `progress(done, total)` as it goes: after each batch of geodesic
/// searches (HCD geodesic), after each phase (HCD heat), once at the end otherwise. The result
/// is the same as [`diffuse`]'s.
pub fn diffuse_with_progress(
    mesh: &Mesh,
    topology: &Topology,
    face_hits: &[f64],
    params: &DiffusionParams,
    progress: &dyn Fn(u64, u64),
) -> Vec<f64> {
    PreparedDiffusion::for_one_map(mesh, topology, params)
        .diffuse_with_progress(face_hits, progress)
}

/// Eq. 9's kernel on one mesh with one set of parameters, with everything that does not depend
/// on the hits built once: for HCD geodesic the face graph with its unfolding steps, the
/// partition of the faces into clusters and each cluster's truncated search (kept from the
/// second map on); for HCD heat each face's kernel mass and the whole mesh's cotangent
/// Laplacian and Cholesky factorisation (made by the first map that needs them). Each map
/// equals [`diffuse`]'s bit for bit ([`diffuse`] is this, built for one map by
/// [`PreparedDiffusion::for_one_map`], whose geodesic searches reach only what that map reads;
/// see there for the rare exception). `Sync`: maps of one mesh may be built in parallel from
/// one `PreparedDiffusion`.
pub struct PreparedDiffusion<'a> {
    params: DiffusionParams,
    kernel: Kernel<'a>,
}

enum Kernel<'a> {
    Direct,
    Euclidean {
        mesh: &'a Mesh,
        sigma_length: f64,
        cutoff: f64,
    },
    Geodesic(geodesic::GeodesicKernel<'a>),
    Heat(heat::HeatKernel<'a>),
}

impl<'a> PreparedDiffusion<'a> {
    /// Builds the hit-independent parts for `params` on `mesh` (in its own units; `sigma` and
    /// the cut-off are fractions of its AABB diagonal, as in [`diffuse`]).
    pub fn new(mesh: &'a Mesh, topology: &'a Topology, params: &DiffusionParams) -> Self {
        let diag = mesh.aabb_diagonal() as f64;
        let sigma_length = params.sigma * diag;
        let cutoff = params.cutoff_sigmas * sigma_length;
        let kernel = match (params.method, params.hcd_mode) {
            (Method::Direct, _) => Kernel::Direct,
            (Method::Euclidean, _) => Kernel::Euclidean {
                mesh,
                sigma_length,
                cutoff,
            },
            (Method::Hcd, HcdMode::Geodesic) => Kernel::Geodesic(geodesic::GeodesicKernel::new(
                mesh,
                topology,
                sigma_length,
                cutoff,
                params.merge_radius_sigmas * sigma_length,
            )),
            (Method::Hcd, HcdMode::Heat) => Kernel::Heat(heat::HeatKernel::new(
                mesh,
                topology,
                sigma_length,
                heat::HeatOptions::fitted(params.heat_steps),
            )),
        };
        PreparedDiffusion {
            params: params.clone(),
            kernel,
        }
    }

    /// [`PreparedDiffusion::new`] for a single map (a lone ground truth, as [`diffuse`]): HCD
    /// geodesic's searches then reach only as far as that map's sums read (the cut-off, plus
    /// for a cluster summed member by member its farthest hit member) instead of serving every
    /// map of the mesh, and none is kept. Its maps equal those of [`PreparedDiffusion::new`]
    /// except, rarely, near the cut-off: a face that the longer search reaches within it only
    /// through faces beyond it. Other methods are as [`PreparedDiffusion::new`] builds them.
    pub fn for_one_map(mesh: &'a Mesh, topology: &'a Topology, params: &DiffusionParams) -> Self {
        let mut prepared = PreparedDiffusion::new(mesh, topology, params);
        if let Kernel::Geodesic(kernel) = prepared.kernel {
            prepared.kernel = Kernel::Geodesic(kernel.for_one_map());
        }
        prepared
    }

    /// The parameters it was built for.
    pub fn params(&self) -> &DiffusionParams {
        &self.params
    }

    /// S_diff per face from S_raw per face (hit counts), as [`diffuse`].
    pub fn diffuse(&self, face_hits: &[f64]) -> Vec<f64> {
        self.diffuse_with_progress(face_hits, &|_, _| {})
    }

    /// [`Self::diffuse`], calling `progress(done, total)` as [`diffuse_with_progress`] says.
    pub fn diffuse_with_progress(
        &self,
        face_hits: &[f64],
        progress: &dyn Fn(u64, u64),
    ) -> Vec<f64> {
        let once = || progress(1, 1);
        match &self.kernel {
            Kernel::Direct => {
                once();
                face_hits.to_vec()
            }
            Kernel::Euclidean {
                mesh,
                sigma_length,
                cutoff,
            } => {
                let out = euclidean::euclidean_diffuse(mesh, face_hits, *sigma_length, *cutoff);
                once();
                out
            }
            Kernel::Geodesic(kernel) => kernel.diffuse(face_hits, progress),
            Kernel::Heat(kernel) => kernel.diffuse(face_hits, None, progress),
        }
    }
}

#[cfg(test)]
mod tests {
    use std::sync::Mutex;

    use meshgaze_mesh::{procedural, Topology};

    use super::*;

    #[test]
    fn a_prepared_kernel_is_shared_between_threads() {
        fn shared<T: Send + Sync>() {}
        shared::<PreparedDiffusion<'static>>();
    }

    #[test]
    fn progress_ends_at_its_total_and_leaves_the_result_unchanged() {
        let mesh = procedural::icosphere(1.0, 3);
        let topo = Topology::build(&mesh);
        let hits: Vec<f64> = (0..mesh.faces.len()).map(|f| (f % 3) as f64).collect();
        for (method, hcd_mode) in [
            (Method::Direct, HcdMode::Geodesic),
            (Method::Euclidean, HcdMode::Geodesic),
            (Method::Hcd, HcdMode::Geodesic),
            (Method::Hcd, HcdMode::Heat),
        ] {
            let params = DiffusionParams {
                method,
                hcd_mode,
                ..DiffusionParams::default()
            };
            let calls = Mutex::new(Vec::new());
            let reported = diffuse_with_progress(&mesh, &topo, &hits, &params, &|d, t| {
                calls.lock().unwrap().push((d, t))
            });
            assert_eq!(
                reported,
                diffuse(&mesh, &topo, &hits, &params),
                "{method:?}"
            );
            let calls = calls.into_inner().unwrap();
            let &(done, total) = calls.last().expect("progress is reported");
            assert_eq!(done, total, "{method:?} {hcd_mode:?}");
            assert!(calls
                .windows(2)
                .all(|w| w[0].0 < w[1].0 && w[0].1 == w[1].1));
        }
    }
}

//! Diffusion kernels prepared once per mesh and parameters
//! (`meshgaze_diffusion::PreparedDiffusion`: the geodesic face graph, the heat method's
//! factorisation) and kept with the mesh, so that every later `diffuse` on it with the same
//! parameters (each participant, split and parity of a dataset) reuses them. Each map is the
//! same as a fresh `diffuse`'s, bit for bit.

use std::sync::{Arc, Mutex};

use meshgaze_diffusion::{DiffusionParams, PreparedDiffusion};
use meshgaze_mesh::PreparedMesh;

self_cell::self_cell!(
    /// A prepared kernel together with the mesh it borrows.
    pub struct Kernel {
        owner: Arc<PreparedMesh>,
        #[not_covariant]
        dependent: PreparedDiffusion,
    }
);

impl Kernel {
    /// The ground truth of `face_hits` (steps 3-6) through the pipeline's one composition.
    pub fn ground_truth(
        &self,
        face_hits: &[f64],
        map: &meshgaze_map::MapParams,
    ) -> anyhow::Result<(meshgaze_map::SaliencyMap, meshgaze_pipeline::GtTimings)> {
        self.with_dependent(|m, k| {
            meshgaze_pipeline::ground_truth(m, k, face_hits, map, &meshgaze_pipeline::Quiet)
        })
    }
}

/// How many parameter sets a mesh keeps prepared kernels for; the oldest is dropped first (a
/// heat factorisation of a large mesh takes memory).
const KEPT: usize = 4;

/// The prepared kernels of one mesh, by parameters.
#[derive(Default)]
pub struct Kernels {
    kept: Mutex<Vec<(DiffusionParams, Arc<Kernel>)>>,
}

impl Kernels {
    /// The kernel for `params` on `mesh`, built on first use (`params` must be checked).
    pub fn get(&self, mesh: &Arc<PreparedMesh>, params: &DiffusionParams) -> Arc<Kernel> {
        if let Some(k) = self.lookup(params) {
            return k;
        }
        let built = Arc::new(Kernel::new(mesh.clone(), |m| {
            PreparedDiffusion::new(&m.mesh, &m.topology, params)
        }));
        let mut kept = self.kept.lock().unwrap_or_else(|e| e.into_inner());
        if let Some((_, k)) = kept.iter().find(|(p, _)| p == params) {
            return k.clone();
        }
        if kept.len() == KEPT {
            kept.remove(0);
        }
        kept.push((params.clone(), built.clone()));
        built
    }

    fn lookup(&self, params: &DiffusionParams) -> Option<Arc<Kernel>> {
        let kept = self.kept.lock().unwrap_or_else(|e| e.into_inner());
        kept.iter()
            .find(|(p, _)| p == params)
            .map(|(_, k)| k.clone())
    }

    /// The number of kernels kept (for tests of the reuse).
    pub fn len(&self) -> usize {
        self.kept.lock().unwrap_or_else(|e| e.into_inner()).len()
    }
}

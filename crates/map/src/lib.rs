//! Map: the fifth stage of the pipeline. Diffused per-face density (Eq. 9) becomes the
//! per-vertex saliency map: face-to-vertex mean (Eq. 10), Laplacian smoothing (Eq. 11), min-max
//! normalization, and gamma + colormap for display (METHOD step 6).

mod colormap;
mod params;
mod smooth;

pub use colormap::Colormap;
pub use params::MapParams;
pub use smooth::{face_to_vertex, laplacian_smooth, normalize_min_max};

use meshgaze_mesh::Topology;
use rayon::prelude::*;

/// The ground truth of one mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct SaliencyMap {
    /// Per vertex, in [0, 1], before gamma: the ground truth for metrics and training.
    pub vertex_saliency: Vec<f32>,
    /// Per face: normalized S_diff.
    pub face_saliency: Vec<f32>,
    /// Per vertex display colour: colormap(vertex_saliency ^ gamma).
    pub colors: Vec<[u8; 3]>,
    /// True if the input had no signal at all (the map is all zeros).
    pub empty: bool,
}

/// Steps 4-6 of the GT pipeline, shared by HCD and both baselines.
pub fn build_map(topology: &Topology, face_density: &[f64], params: &MapParams) -> SaliencyMap {
    // The face values and the vertex rows the mapping reads (built on first use, the 1-ring from
    // the vertex-face incidence) are independent: built side by side.
    let (face_saliency, vertex) = rayon::join(
        || normalize_min_max(face_density),
        || {
            let _ = &*topology.vertex_faces;
            let (vertex, _) = rayon::join(
                || face_to_vertex(topology, face_density),
                || &*topology.vertex_neighbors,
            );
            vertex
        },
    );
    let smoothed = laplacian_smooth(
        topology,
        &vertex,
        params.smoothing_lambda,
        params.smoothing_iterations,
    );
    let vertex_saliency = normalize_min_max(&smoothed);
    let empty = face_density.iter().all(|&v| v == 0.0);
    let colors = colors(&vertex_saliency, params);
    SaliencyMap {
        vertex_saliency,
        face_saliency,
        colors,
        empty,
    }
}

/// Step 6's display colours: colormap(s ^ gamma) per vertex (in parallel: each vertex's colour
/// is its own).
fn colors(vertex_saliency: &[f32], params: &MapParams) -> Vec<[u8; 3]> {
    vertex_saliency
        .par_iter()
        .map(|&s| params.colormap.rgb8((s as f64).powf(params.gamma)))
        .collect()
}

impl SaliencyMap {
    /// A map given per vertex in [0, 1] (a predictor's): each face the mean of its corners,
    /// min-max normalized, and the colours of step 6, so that it is written like a ground truth.
    pub fn from_vertex(
        vertex_saliency: Vec<f32>,
        faces: &[[u32; 3]],
        params: &MapParams,
    ) -> SaliencyMap {
        let face: Vec<f64> = faces
            .iter()
            .map(|f| {
                f.iter()
                    .map(|&v| f64::from(vertex_saliency[v as usize]))
                    .sum::<f64>()
                    / 3.0
            })
            .collect();
        let empty = vertex_saliency.iter().all(|&v| v == 0.0);
        SaliencyMap {
            face_saliency: normalize_min_max(&face),
            colors: colors(&vertex_saliency, params),
            vertex_saliency,
            empty,
        }
    }
}

//! A seeded, realistic observer simulator: synthetic VR eye-tracking recordings of a mesh on a
//! turntable, following the paper's acquisition protocol (METHOD, "Acquisition protocol"), with a
//! known per-vertex saliency truth that the pipeline should recover.
//!
//! Each observer stands in the tracked area with a slowly swaying head, makes log-normal
//! fixations on visible surface points drawn in proportion to the truth field (smooth pursuit of
//! the turning point), main-sequence saccades between them, blinks, and tracker noise. The
//! output is a [`Recording`] in head-pose form plus the [`Scene`] that reproduces each ray in the
//! mesh frame. See docs/simulator.md for the model and every parameter.

#![warn(missing_docs)]

mod observer;
mod params;
mod rng;
mod truth;

use glam::DVec3;
use meshgaze_gaze::{Recording, Scene, TurntableParams};
use meshgaze_mesh::Mesh;
use meshgaze_sampling::Caster;
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;

pub use params::SimulatorParams;
pub use truth::{procedural_truth, PROCEDURAL_FLOOR};

/// Why a simulation could not run. Messages name the offending value.
#[derive(Debug, thiserror::Error)]
pub enum SimulateError {
    /// The mesh has no vertex or no face.
    #[error("the mesh has no faces or no vertices ({vertices} vertices, {faces} faces)")]
    EmptyMesh {
        /// Vertex count.
        vertices: usize,
        /// Face count.
        faces: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("mesh vertex {index} has a non-finite coordinate")]
    NonFiniteMesh {
        /// The vertex.
        index: usize,
    },
    /// A face refers to a vertex that does not exist.
    #[error("mesh face {face} refers to vertex {index}, but the mesh has {vertices} vertices")]
    FaceIndex {
        /// The face.
        face: usize,
        /// The bad vertex index.
        index: u32,
        /// Vertex count.
        vertices: usize,
    },
    /// All vertices coincide: the mesh cannot be scaled to `mesh_size_m`.
    #[error("the mesh has zero size (AABB diagonal {diagonal})")]
    ZeroSize {
        /// The AABB diagonal.
        diagonal: f64,
    },
    /// The truth field does not have one value per vertex.
    #[error("truth has {got} values but the mesh has {expected} vertices (one value per vertex is needed)")]
    TruthLength {
        /// Values given.
        got: usize,
        /// Vertex count.
        expected: usize,
    },
    /// A truth value is NaN, infinite or negative.
    #[error("truth value at vertex {index} is {value}: values must be finite and >= 0")]
    TruthValue {
        /// The vertex.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// Every truth value is zero.
    #[error("truth is zero at every vertex: nothing would be looked at")]
    TruthAllZero,
    /// Truth is non-zero only on vertices that no non-degenerate face uses.
    #[error("truth is zero on every non-degenerate face: nothing would be looked at")]
    TruthZeroOnFaces,
    /// No face can be fixated: all are degenerate, or none faces an observer's eye.
    #[error("no visible face: {reason}")]
    NoVisibleFace {
        /// What was tried.
        reason: String,
    },
    /// A parameter is out of range.
    #[error("bad simulator parameter `{name}`: {message}")]
    BadParam {
        /// The field of [`SimulatorParams`].
        name: &'static str,
        /// What is wrong with it.
        message: String,
    },
}

/// How a fixation's target was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TargetSource {
    /// Drawn in proportion to truth x area and visible: the normal case.
    Truth,
    /// Truth draws all failed (the salient parts were hidden); drawn by area among visible points.
    Area,
    /// Area draws failed too; the first hit of a random ray into the mesh's bounding sphere.
    Ray,
    /// Nothing visible was found; the observer kept looking at the previous target.
    Repeat,
}

/// One simulated fixation: the ground truth of where an observer looked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fixation {
    /// Index into [`Recording::subjects`].
    pub subject: u32,
    /// Start time in seconds from the start of the subject's trial.
    pub start_t: f64,
    /// Duration in seconds (the last fixation is cut at the end of the trial).
    pub duration_s: f64,
    /// Duration of the saccade that led to this fixation, seconds (0 for the first).
    pub saccade_s: f64,
    /// The fixated point in the mesh's own frame (file units); it turns with the mesh.
    pub target: DVec3,
    /// The face that contains `target`.
    pub face: u32,
    /// How the target was drawn.
    pub source: TargetSource,
}

/// The result of [`simulate`]: the recording and scene to feed the pipeline, plus the truth used
/// and every fixation, for checking what the pipeline recovers.
#[derive(Debug, Clone)]
pub struct Simulation {
    /// All samples, subject by subject, in time order (head-pose form, metres, right-handed).
    pub recording: Recording,
    /// How the mesh was shown: position, size, up axis and each subject's turntable start yaw.
    pub scene: Scene,
    /// The per-vertex saliency field that drove target selection (given or procedural).
    pub truth: Vec<f32>,
    /// Every fixation, subject by subject, in time order.
    pub fixations: Vec<Fixation>,
}

/// The name of observer `k` (0-based): `P01`, `P02`, ...
pub fn subject_name(k: usize) -> String {
    format!("P{:02}", k + 1)
}

/// Random stream purposes (see [`rng::stream`]).
pub(crate) const STREAM_YAW: u64 = 0;
pub(crate) const STREAM_OBSERVER: u64 = 1;

fn check_mesh(mesh: &Mesh) -> Result<f64, SimulateError> {
    let (vertices, faces) = (mesh.positions.len(), mesh.faces.len());
    if vertices == 0 || faces == 0 {
        return Err(SimulateError::EmptyMesh { vertices, faces });
    }
    if let Some(index) = mesh.positions.iter().position(|p| !p.is_finite()) {
        return Err(SimulateError::NonFiniteMesh { index });
    }
    for (face, f) in mesh.faces.iter().enumerate() {
        if let Some(&index) = f.iter().find(|&&i| i as usize >= vertices) {
            return Err(SimulateError::FaceIndex {
                face,
                index,
                vertices,
            });
        }
    }
    let diagonal = mesh.aabb_diagonal() as f64;
    if !(diagonal.is_finite() && diagonal > 0.0) {
        return Err(SimulateError::ZeroSize { diagonal });
    }
    Ok(diagonal)
}

/// The scene of a simulation: mesh AABB centre at `(0, mesh_height_m, 0)` (the turntable axis
/// passes through the mesh file's origin), diagonal `mesh_size_m`, each subject's start yaw drawn
/// uniformly in [0, 360).
fn build_scene(mesh: &Mesh, diagonal: f64, params: &SimulatorParams, names: &[String]) -> Scene {
    let mut scene = Scene {
        mesh_size: Some(params.mesh_size_m),
        up_axis: params.up_axis,
        turntable: TurntableParams {
            speed_deg_s: params.turntable_deg_s,
            start_yaw_deg: 0.0,
            start_yaw_deg_by_subject: names
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let mut rng = rng::stream(params.seed, k as u64, STREAM_YAW);
                    (name.clone(), rng.random_range(0.0..360.0))
                })
                .collect(),
        },
        ..Default::default()
    };
    let (lo, hi) = mesh.aabb();
    let centre = ((lo + hi) * 0.5).as_dvec3();
    let y = scene.pose(0.0, diagonal).mesh_to_world(centre).y;
    scene.mesh_position = [0.0, params.mesh_height_m - y, 0.0];
    scene
}

/// Simulates `params.observers` observers looking at `mesh` on the turntable. Target points are
/// drawn in proportion to `truth` (one non-negative value per vertex; [`procedural_truth`] with
/// `params.seed` when `None`). `progress` is called, possibly from several threads, with the
/// number of samples generated since its last call; the calls add up to the sample count.
///
/// Deterministic: the same inputs give the same output on any number of rayon threads.
pub fn simulate(
    mesh: &Mesh,
    truth: Option<&[f32]>,
    params: &SimulatorParams,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Simulation, SimulateError> {
    params.check()?;
    let diagonal = check_mesh(mesh)?;
    let truth = match truth {
        Some(t) => {
            truth::check_truth(mesh, t)?;
            t.to_vec()
        }
        None => procedural_truth(mesh, params.seed),
    };
    let names: Vec<String> = (0..params.observers).map(subject_name).collect();
    let scene = build_scene(mesh, diagonal, params, &names);
    let world = observer::World::new(mesh, &truth, diagonal, &scene, params)?;
    let caster = Caster::new(mesh);
    let per_observer: Vec<Result<observer::Output, SimulateError>> = (0..params.observers)
        .into_par_iter()
        .map(|k| world.run(&caster, k, &names[k], progress))
        .collect();
    let mut recording = Recording {
        subjects: names,
        stimuli: Vec::new(),
        samples: Vec::with_capacity(params.observers * params.samples_per_observer()),
    };
    let mut fixations = Vec::new();
    for out in per_observer {
        let out = out?;
        recording.samples.extend(out.samples);
        fixations.extend(out.fixations);
    }
    Ok(Simulation {
        recording,
        scene,
        truth,
        fixations,
    })
}

#[cfg(test)]
mod tests;

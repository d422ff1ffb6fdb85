//! Gaze: the second stage of the pipeline. A [`Recording`] (canonical CSV, one row per eye
//! tracker sample) and a [`Scene`] (TOML: how the mesh was shown) give, for every valid sample,
//! the gaze ray in the mesh's own frame ([`Scene::ray_in_mesh_frame`]).

mod error;
mod fixations;
pub mod formats;
mod frames;
pub mod profile;
mod recording;
mod scene;

pub use error::GazeError;
pub use fixations::{
    detect_fixations, Detector, Fixation, FixationCounts, FixationParams, Fixations,
};
pub use frames::{Frame, Units};
pub use recording::{check_stimulus_name, GazeSample, MeshRay, Recording, SampleGaze, SkipCounts};
pub use scene::{MeshPose, Scene, StimulusScene, TurntableOverride, TurntableParams, UpAxis};

/// A ray: origin and unit direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ray {
    pub origin: glam::DVec3,
    pub direction: glam::DVec3,
}

//! Sampling: the third stage of the pipeline. Each gaze sample becomes a bundle of rays
//! (View Cone Sampling, Eqs. 1-4, [`view_cone`], or Single Ray Sampling), cast against the mesh
//! ([`caster::Caster`]); hits that pass the grazing filter (Eq. 5) accumulate per face
//! ([`hits::FaceHits`], Eq. 8).

pub mod caster;
pub mod grazing;
pub mod hits;
mod lanes;
mod packet;
pub mod params;
pub mod reference;
pub mod rng;
#[cfg(test)]
mod test_support;
pub mod view_cone;

pub use caster::{Caster, Hit};
pub use hits::{acquire, sample_recording, FaceHits, RayCounts, SampleRay, SamplingSummary};
pub use params::{SamplingParams, Spread, Strategy};

//! Diffusion: the fourth stage of the pipeline. Per-face gaze density S_raw (Eq. 8) is spread
//! over the surface by a Gaussian kernel (Eq. 9): along the surface for HCD ([`geodesic`] or
//! [`heat`]), through space for the Euclidean baseline ([`euclidean`]), or not at all (Direct).

pub mod params;

pub use params::{DiffusionParams, HcdMode, Method};

//! The simulator's parameters, defaulting to the paper's acquisition protocol (METHOD,
//! "Acquisition protocol"). Every field is described, with its rationale, in docs/simulator.md.

use meshgaze_gaze::UpAxis;
use serde::{Deserialize, Serialize};

use crate::SimulateError;

/// Everything the observer model needs. `Default` is the paper's protocol (22 observers, 25 s at
/// 90 Hz, turntable at 15 deg/s, 3 m x 3 m area) with realistic VR eye-tracker values for the
/// rest; missing fields in a TOML/JSON file take these defaults, unknown fields are errors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimulatorParams {
    /// Number of simulated observers (subjects `P01`, `P02`, ...).
    pub observers: usize,
    /// Length of each observer's trial in seconds.
    pub duration_s: f64,
    /// Eye tracker sampling rate in Hz; `round(duration_s * rate_hz)` samples per observer.
    pub rate_hz: f64,
    /// Turntable speed in degrees per second (counter-clockwise seen from above).
    pub turntable_deg_s: f64,
    /// Seed of every random draw; the same seed gives the same output on any thread count.
    pub seed: u64,
    /// Which axis of the mesh file points up (passed to the scene's `up_axis`).
    pub up_axis: UpAxis,
    /// World AABB diagonal of the shown mesh, in metres (the scene's `mesh_size`).
    pub mesh_size_m: f64,
    /// World height of the mesh's AABB centre, in metres (a pedestal below eye height).
    pub mesh_height_m: f64,
    /// Range `[min, max]` of each observer's horizontal distance to the turntable axis, metres.
    pub distance_m: [f64; 2],
    /// Side of the square tracked area centred on the turntable axis, metres.
    pub area_m: f64,
    /// Mean standing height of the tracked head point (at eye level), metres.
    pub eye_height_m: f64,
    /// Standard deviation of the head height between observers, metres.
    pub eye_height_sd_m: f64,
    /// Largest excursion of the slow postural head sway along each horizontal axis, metres
    /// (half of it vertically).
    pub head_sway_m: f64,
    /// Largest head yaw and pitch jitter around the look-at orientation, degrees (half of it in
    /// roll).
    pub head_rotation_jitter_deg: f64,
    /// Fraction of the way from the mesh centre to the current gaze target that the head turns
    /// towards (0: head always aims at the mesh centre, 1: head points at the target).
    pub head_follow: f64,
    /// Time constant of the head's first-order lag behind its aim point, seconds.
    pub head_lag_s: f64,
    /// The cyclopean eye in the head frame (x right, y up, -z forward), metres: the head point
    /// is the head's centre of rotation, the eyes are in front of it.
    pub eye_offset_m: [f64; 3],
    /// Median fixation duration, milliseconds (durations are log-normal).
    pub fixation_median_ms: f64,
    /// Sigma of the natural log of the fixation duration.
    pub fixation_log_sigma: f64,
    /// Fixation durations are clamped to `[min, max]` milliseconds.
    pub fixation_range_ms: [f64; 2],
    /// Saccade durations `[min, max]` milliseconds; `min` is also the main-sequence intercept.
    pub saccade_ms: [f64; 2],
    /// Main-sequence slope: saccade duration = `saccade_ms[0]` + slope * amplitude (deg),
    /// clamped to `saccade_ms[1]`.
    pub saccade_ms_per_deg: f64,
    /// Tracker precision: per-sample Gaussian angular noise, sigma per axis (two axes
    /// orthogonal to the gaze), degrees. The radial RMS error is `sqrt(2)` times this.
    pub tracker_noise_deg: f64,
    /// Tracker accuracy: a constant per-observer angular offset after calibration, sigma per
    /// axis (yaw and pitch in the head frame), degrees.
    pub calibration_error_deg: f64,
    /// Expected fraction of invalid samples, produced as blinks.
    pub invalid_fraction: f64,
    /// Blink (tracker loss) durations, uniform in `[min, max]` milliseconds.
    pub blink_ms: [f64; 2],
    /// A fixation target must be seen at an angle whose cosine to the face normal exceeds this
    /// (nobody fixates a surface seen edge-on).
    pub min_view_cos: f64,
    /// Foreshortening preference: a visible candidate target seen at angle `theta` from its
    /// face normal is kept with probability `cos(theta)^view_cos_exponent`, so that gaze spreads
    /// over the object's image (its projected area) rather than its surface area. 0 disables it.
    pub view_cos_exponent: f64,
    /// Treat both sides of every face as visible (for meshes with inconsistent winding).
    pub double_sided: bool,
    /// Rejection-sampling tries per target and per stage before falling back.
    pub target_tries: usize,
}

impl Default for SimulatorParams {
    fn default() -> Self {
        SimulatorParams {
            observers: 22,
            duration_s: 25.0,
            rate_hz: 90.0,
            turntable_deg_s: 15.0,
            seed: 0,
            up_axis: UpAxis::Y,
            mesh_size_m: 0.8,
            mesh_height_m: 1.2,
            distance_m: [1.0, 2.0],
            area_m: 3.0,
            eye_height_m: 1.65,
            eye_height_sd_m: 0.07,
            head_sway_m: 0.02,
            head_rotation_jitter_deg: 1.5,
            head_follow: 0.3,
            head_lag_s: 0.2,
            eye_offset_m: [0.0, 0.0, -0.08],
            fixation_median_ms: 250.0,
            fixation_log_sigma: 0.45,
            fixation_range_ms: [80.0, 2000.0],
            saccade_ms: [20.0, 60.0],
            saccade_ms_per_deg: 2.2,
            tracker_noise_deg: 0.5,
            calibration_error_deg: 0.5,
            invalid_fraction: 0.02,
            blink_ms: [100.0, 300.0],
            min_view_cos: 0.1,
            view_cos_exponent: 1.0,
            double_sided: false,
            target_tries: 64,
        }
    }
}

fn bad(name: &'static str, message: impl Into<String>) -> SimulateError {
    SimulateError::BadParam {
        name,
        message: message.into(),
    }
}

fn positive(name: &'static str, v: f64) -> Result<(), SimulateError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(bad(name, format!("must be a finite number > 0, got {v}")))
    }
}

fn non_negative(name: &'static str, v: f64) -> Result<(), SimulateError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(bad(name, format!("must be a finite number >= 0, got {v}")))
    }
}

fn range(name: &'static str, r: [f64; 2]) -> Result<(), SimulateError> {
    if r.iter().all(|v| v.is_finite() && *v > 0.0) && r[0] <= r[1] {
        Ok(())
    } else {
        Err(bad(
            name,
            format!(
                "must be [min, max] with 0 < min <= max, got [{}, {}]",
                r[0], r[1]
            ),
        ))
    }
}

impl SimulatorParams {
    /// The parameters of a TOML file (any field of docs/simulator.md; the others keep their
    /// defaults; an unknown one is an error). Errors name the file.
    pub fn load(path: &std::path::Path) -> Result<SimulatorParams, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Samples per observer: `round(duration_s * rate_hz)`.
    pub fn samples_per_observer(&self) -> usize {
        (self.duration_s * self.rate_hz).round() as usize
    }

    /// Checks every parameter, naming the first bad one.
    pub fn check(&self) -> Result<(), SimulateError> {
        if self.observers == 0 {
            return Err(bad("observers", "must be at least 1"));
        }
        positive("duration_s", self.duration_s)?;
        positive("rate_hz", self.rate_hz)?;
        let n = self.duration_s * self.rate_hz;
        if n.round() < 1.0 {
            return Err(bad(
                "duration_s",
                format!("duration_s * rate_hz = {n} gives no sample"),
            ));
        }
        if n > u32::MAX as f64 {
            return Err(bad(
                "duration_s",
                format!("duration_s * rate_hz = {n} samples is too many"),
            ));
        }
        if !self.turntable_deg_s.is_finite() {
            return Err(bad("turntable_deg_s", "must be finite"));
        }
        positive("mesh_size_m", self.mesh_size_m)?;
        if !self.mesh_height_m.is_finite() {
            return Err(bad("mesh_height_m", "must be finite"));
        }
        range("distance_m", self.distance_m)?;
        positive("area_m", self.area_m)?;
        let corner = self.area_m / std::f64::consts::SQRT_2;
        if self.distance_m[0] >= corner {
            return Err(bad(
                "distance_m",
                format!(
                    "min distance {} m leaves no standing room in the {} m square (corners are {corner:.3} m away)",
                    self.distance_m[0], self.area_m
                ),
            ));
        }
        if self.distance_m[0] <= 0.5 * self.mesh_size_m {
            return Err(bad(
                "distance_m",
                format!(
                    "min distance {} m must exceed half of mesh_size_m ({} m) so that observers stand outside the mesh",
                    self.distance_m[0],
                    0.5 * self.mesh_size_m
                ),
            ));
        }
        if !self.eye_height_m.is_finite() {
            return Err(bad("eye_height_m", "must be finite"));
        }
        non_negative("eye_height_sd_m", self.eye_height_sd_m)?;
        non_negative("head_sway_m", self.head_sway_m)?;
        non_negative("head_rotation_jitter_deg", self.head_rotation_jitter_deg)?;
        if self.head_rotation_jitter_deg > 45.0 {
            return Err(bad(
                "head_rotation_jitter_deg",
                "must be at most 45 degrees",
            ));
        }
        if !(0.0..=1.0).contains(&self.head_follow) {
            return Err(bad(
                "head_follow",
                format!("must be in [0, 1], got {}", self.head_follow),
            ));
        }
        non_negative("head_lag_s", self.head_lag_s)?;
        if !self.eye_offset_m.iter().all(|v| v.is_finite()) {
            return Err(bad("eye_offset_m", "must be finite"));
        }
        positive("fixation_median_ms", self.fixation_median_ms)?;
        non_negative("fixation_log_sigma", self.fixation_log_sigma)?;
        range("fixation_range_ms", self.fixation_range_ms)?;
        range("saccade_ms", self.saccade_ms)?;
        non_negative("saccade_ms_per_deg", self.saccade_ms_per_deg)?;
        for (name, v) in [
            ("tracker_noise_deg", self.tracker_noise_deg),
            ("calibration_error_deg", self.calibration_error_deg),
        ] {
            non_negative(name, v)?;
            if v > 10.0 {
                return Err(bad(name, format!("must be at most 10 degrees, got {v}")));
            }
        }
        if !(self.invalid_fraction.is_finite() && (0.0..0.9).contains(&self.invalid_fraction)) {
            return Err(bad(
                "invalid_fraction",
                format!("must be in [0, 0.9), got {}", self.invalid_fraction),
            ));
        }
        range("blink_ms", self.blink_ms)?;
        if !(self.min_view_cos.is_finite() && (0.0..1.0).contains(&self.min_view_cos)) {
            return Err(bad(
                "min_view_cos",
                format!("must be in [0, 1), got {}", self.min_view_cos),
            ));
        }
        non_negative("view_cos_exponent", self.view_cos_exponent)?;
        if self.target_tries == 0 {
            return Err(bad("target_tries", "must be at least 1"));
        }
        Ok(())
    }
}

//! Fixation detection on the gaze direction, per subject: the velocity-threshold (I-VT) and
//! dispersion-threshold (I-DT) identification of Salvucci and Goldberg (2000), with the
//! minimum duration and the merging of adjacent fixations of the Tobii I-VT filter (Olsen 2012).
//! Angles are degrees of visual angle of the head-frame gaze (the world direction for a
//! recording in world-ray form). Each fixation becomes one gaze sample ([`detect_fixations`]).

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::{GazeSample, Ray, Recording, SampleGaze};

/// Which identification algorithm groups samples into fixations.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Detector {
    /// Velocity threshold: a sample whose angular velocity is below the threshold is in a
    /// fixation (Salvucci and Goldberg 2000, I-VT).
    #[default]
    Ivt,
    /// Dispersion threshold: a window of at least the minimum duration whose dispersion stays
    /// below the threshold is a fixation (Salvucci and Goldberg 2000, I-DT).
    Idt,
}

/// Parameters of fixation detection, with the usual defaults ([`FixationParams::new`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FixationParams {
    pub detector: Detector,
    /// I-VT: samples slower than this (deg/s) are fixation samples (30, Olsen 2012).
    pub velocity_threshold_deg_s: f64,
    /// I-DT: the largest dispersion (horizontal plus vertical range, deg) of a fixation (1.0).
    pub dispersion_threshold_deg: f64,
    /// Fixations shorter than this (seconds, first to last sample) are dropped: 0.06 for I-VT
    /// (Olsen 2012), 0.1 for I-DT (Salvucci and Goldberg 2000).
    pub min_duration_s: f64,
    /// Adjacent fixations at most this far apart in time (seconds) ...
    pub merge_max_gap_s: f64,
    /// ... and in mean direction (deg) are merged, with the valid samples between (0.075 s and
    /// 0.5 deg, Olsen 2012). A gap of 0 turns merging off.
    pub merge_max_angle_deg: f64,
}

impl FixationParams {
    /// The defaults of `detector`.
    pub fn new(detector: Detector) -> FixationParams {
        FixationParams {
            detector,
            velocity_threshold_deg_s: 30.0,
            dispersion_threshold_deg: 1.0,
            min_duration_s: match detector {
                Detector::Ivt => 0.06,
                Detector::Idt => 0.1,
            },
            merge_max_gap_s: 0.075,
            merge_max_angle_deg: 0.5,
        }
    }

    /// Checks ranges; the message names the offending parameter.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("velocity threshold", self.velocity_threshold_deg_s),
            ("dispersion threshold", self.dispersion_threshold_deg),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("the fixation {name} must be > 0, got {v}"));
            }
        }
        let non_negative = [
            ("minimum fixation duration", self.min_duration_s),
            ("fixation merge gap", self.merge_max_gap_s),
            ("fixation merge angle", self.merge_max_angle_deg),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("the {name} must be >= 0, got {v}"));
            }
        }
        Ok(())
    }
}

/// One detected fixation: a run of samples of one subject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixation {
    pub subject: u32,
    /// Positions in [`Recording::samples`] of its first and last sample.
    pub first: usize,
    pub last: usize,
    /// Times of its first and last sample.
    pub t_start: f64,
    pub t_end: f64,
    /// Usable samples it averages.
    pub samples: usize,
}

impl Fixation {
    /// Duration: last sample's time minus the first's.
    pub fn duration_s(&self) -> f64 {
        self.t_end - self.t_start
    }
}

/// Counts of a detection, for `summary.json`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct FixationCounts {
    pub fixations: usize,
    /// Raw samples in the recording, and usable ones inside a fixation.
    pub samples_raw: usize,
    pub samples_in_fixations: usize,
    /// Pairs of adjacent fixations merged, and fixations dropped as too short.
    pub merged: usize,
    pub dropped_short: usize,
    pub mean_duration_s: f64,
    pub total_duration_s: f64,
}

/// The fixations of a recording, and the recording of one sample per fixation.
#[derive(Debug, Clone, PartialEq)]
pub struct Fixations {
    pub fixations: Vec<Fixation>,
    /// One valid sample per fixation, subjects as in the input: mean head position, eye offset
    /// and rotation (sign-aligned quaternion mean), normalized mean gaze direction, time at the
    /// fixation's centre `(t_start + t_end) / 2`, mean `model_yaw_deg` where every sample has
    /// one; numbered per subject from 0.
    pub recording: Recording,
    /// Duration of each fixation, parallel to `recording.samples`.
    pub durations: Vec<f64>,
    pub counts: FixationCounts,
}

/// Angle in degrees between two unit vectors (atan2 form, accurate at small angles).
fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.cross(b).length().atan2(a.dot(b)).to_degrees()
}

/// The direction fixations are detected on: the head-frame gaze, or the world direction.
fn detection_direction(s: &GazeSample) -> Option<DVec3> {
    s.usable_ray()?;
    let d = match s.gaze {
        SampleGaze::Head { gaze, .. } => gaze,
        SampleGaze::World(r) => r.direction,
    };
    Some(d.normalize())
}

/// A run of consecutive usable samples of one subject with increasing times: positions in the
/// recording, times and unit directions.
struct Segment {
    at: Vec<usize>,
    t: Vec<f64>,
    u: Vec<DVec3>,
}

/// The segments of every subject: an unusable sample, or a time that does not increase,
/// ends one.
fn segments(recording: &Recording) -> Vec<Vec<Segment>> {
    let mut by_subject: Vec<Vec<Segment>> =
        (0..recording.subjects.len()).map(|_| Vec::new()).collect();
    let mut open = vec![false; recording.subjects.len()];
    for (i, s) in recording.samples.iter().enumerate() {
        let k = s.subject as usize;
        let (Some(list), Some(open)) = (by_subject.get_mut(k), open.get_mut(k)) else {
            continue;
        };
        let Some(u) = detection_direction(s) else {
            *open = false;
            continue;
        };
        let extends = *open && list.last().is_some_and(|g| g.t.last() < Some(&s.t));
        if !extends {
            list.push(Segment {
                at: Vec::new(),
                t: Vec::new(),
                u: Vec::new(),
            });
        }
        *open = true;
        if let Some(g) = list.last_mut() {
            g.at.push(i);
            g.t.push(s.t);
            g.u.push(u);
        }
    }
    by_subject
}

/// I-VT: maximal runs `[first, last]` (segment indices) of samples whose point-to-point
/// angular velocity from the previous sample is below the threshold (the first sample takes
/// the second's velocity).
fn ivt(g: &Segment, threshold: f64) -> Vec<(usize, usize)> {
    let n = g.t.len();
    let velocity = |i: usize| angle_deg(g.u[i - 1], g.u[i]) / (g.t[i] - g.t[i - 1]);
    let slow: Vec<bool> = (0..n)
        .map(|i| n >= 2 && velocity(i.max(1)) < threshold)
        .collect();
    let mut runs = Vec::new();
    let mut i = 0;
    while i < n {
        if slow[i] {
            let first = i;
            while i + 1 < n && slow[i + 1] {
                i += 1;
            }
            runs.push((first, i));
        }
        i += 1;
    }
    runs
}

/// Horizontal plus vertical range (deg) of directions, as azimuth and elevation about a frame
/// whose forward axis is `forward` (wrap-free for any gaze that stays in front of it).
struct Dispersion {
    forward: DVec3,
    right: DVec3,
    up: DVec3,
    lo: [f64; 2],
    hi: [f64; 2],
}

impl Dispersion {
    fn new(forward: DVec3) -> Dispersion {
        let right = forward.cross(DVec3::Y);
        let right = if right.length() > 1e-6 {
            right.normalize()
        } else {
            forward.cross(DVec3::X).normalize()
        };
        Dispersion {
            forward,
            right,
            up: right.cross(forward),
            lo: [f64::INFINITY; 2],
            hi: [f64::NEG_INFINITY; 2],
        }
    }

    /// The dispersion with `u` added, without adding it.
    fn with(&self, u: DVec3) -> (f64, [f64; 2]) {
        let x = u.dot(self.right).atan2(u.dot(self.forward)).to_degrees();
        let y = u.dot(self.up).clamp(-1.0, 1.0).asin().to_degrees();
        let p = [x, y];
        let d = (0..2)
            .map(|k| self.hi[k].max(p[k]) - self.lo[k].min(p[k]))
            .sum();
        (d, p)
    }

    fn add(&mut self, p: [f64; 2]) {
        for (k, v) in p.iter().enumerate() {
            self.lo[k] = self.lo[k].min(*v);
            self.hi[k] = self.hi[k].max(*v);
        }
    }
}

/// I-DT: a window spanning at least the minimum duration whose dispersion is at most the
/// threshold is grown while it stays so and becomes a fixation; otherwise the window moves on
/// by one sample (Salvucci and Goldberg 2000).
fn idt(g: &Segment, threshold: f64, min_duration: f64) -> Vec<(usize, usize)> {
    let n = g.t.len();
    let mut runs = Vec::new();
    let mut i = 0;
    while i < n {
        let Some(j) = (i..n).find(|&j| g.t[j] - g.t[i] >= min_duration) else {
            break;
        };
        let mut d = Dispersion::new(g.u[i]);
        let mut fits = true;
        for k in i..=j {
            let (disp, p) = d.with(g.u[k]);
            if disp > threshold {
                fits = false;
                break;
            }
            d.add(p);
        }
        if !fits {
            i += 1;
            continue;
        }
        let mut last = j;
        while last + 1 < n {
            let (disp, p) = d.with(g.u[last + 1]);
            if disp > threshold {
                break;
            }
            d.add(p);
            last += 1;
        }
        runs.push((i, last));
        i = last + 1;
    }
    runs
}

/// The normalized mean of unit directions.
fn mean_direction(u: &[DVec3]) -> DVec3 {
    u.iter().copied().sum::<DVec3>().normalize_or_zero()
}

/// Merges adjacent runs at most `gap` seconds and `angle` degrees (between mean directions)
/// apart, with the samples between; returns the runs and the number of merges.
fn merge(
    g: &Segment,
    runs: Vec<(usize, usize)>,
    gap: f64,
    angle: f64,
) -> (Vec<(usize, usize)>, usize) {
    let mut out: Vec<(usize, usize)> = Vec::with_capacity(runs.len());
    let mut merged = 0;
    for (first, last) in runs {
        if let Some(prev) = out.last_mut() {
            let close = g.t[first] - g.t[prev.1] <= gap;
            if gap > 0.0
                && close
                && angle_deg(
                    mean_direction(&g.u[prev.0..=prev.1]),
                    mean_direction(&g.u[first..=last]),
                ) <= angle
            {
                prev.1 = last;
                merged += 1;
                continue;
            }
        }
        out.push((first, last));
    }
    (out, merged)
}

/// Sign-aligned mean of unit quaternions (the chordal mean for rotations close together).
fn mean_rotation(q: &[DQuat]) -> DQuat {
    let first = q.first().copied().unwrap_or(DQuat::IDENTITY);
    let sum = q
        .iter()
        .fold(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0), |acc, &r| {
            let r = if r.dot(first) < 0.0 { -r } else { r };
            acc + r
        });
    sum.normalize()
}

/// The one gaze sample that stands for the samples at `at` (all usable, one subject).
fn fixation_sample(recording: &Recording, at: &[usize], index: u32, t: f64) -> GazeSample {
    let samples: Vec<&GazeSample> = at.iter().map(|&i| &recording.samples[i]).collect();
    let n = samples.len() as f64;
    let mean = |f: &dyn Fn(&GazeSample) -> DVec3| samples.iter().map(|s| f(s)).sum::<DVec3>() / n;
    let head = samples
        .iter()
        .all(|s| matches!(s.gaze, SampleGaze::Head { .. }));
    let gaze = if head {
        let part = |s: &GazeSample| match s.gaze {
            SampleGaze::Head {
                head_position,
                head_rotation,
                eye_offset,
                gaze,
            } => (
                head_position,
                head_rotation.normalize(),
                eye_offset,
                gaze.normalize(),
            ),
            SampleGaze::World(_) => (DVec3::ZERO, DQuat::IDENTITY, DVec3::ZERO, DVec3::ZERO),
        };
        let rotations: Vec<DQuat> = samples.iter().map(|s| part(s).1).collect();
        let gazes: Vec<DVec3> = samples.iter().map(|s| part(s).3).collect();
        SampleGaze::Head {
            head_position: mean(&|s| part(s).0),
            head_rotation: mean_rotation(&rotations),
            eye_offset: mean(&|s| part(s).2),
            gaze: mean_direction(&gazes),
        }
    } else {
        let rays: Vec<Ray> = samples.iter().filter_map(|s| s.usable_ray()).collect();
        let dirs: Vec<DVec3> = rays.iter().map(|r| r.direction).collect();
        SampleGaze::World(Ray {
            origin: rays.iter().map(|r| r.origin).sum::<DVec3>() / rays.len().max(1) as f64,
            direction: mean_direction(&dirs),
        })
    };
    let yaws: Option<Vec<f64>> = samples.iter().map(|s| s.model_yaw_deg).collect();
    GazeSample {
        subject: samples[0].subject,
        index,
        t,
        valid: true,
        gaze,
        model_yaw_deg: yaws.map(|y| y.iter().sum::<f64>() / n),
        stimulus: samples[0].stimulus,
    }
}

/// Detects the fixations of every subject of `recording` with `params`. Unusable samples
/// (flagged invalid, non-finite, zero direction) and times that do not increase end a
/// fixation, and merging never crosses them. Runs are merged first, then dropped when
/// shorter than the minimum duration.
pub fn detect_fixations(recording: &Recording, params: &FixationParams) -> Fixations {
    let mut fixations = Vec::new();
    let mut out = Recording {
        subjects: recording.subjects.clone(),
        samples: Vec::new(),
        stimuli: recording.stimuli.clone(),
    };
    let mut durations = Vec::new();
    let mut counts = FixationCounts {
        samples_raw: recording.samples.len(),
        ..FixationCounts::default()
    };
    for (subject, segs) in segments(recording).into_iter().enumerate() {
        let mut index = 0u32;
        for g in segs {
            let runs = match params.detector {
                Detector::Ivt => ivt(&g, params.velocity_threshold_deg_s),
                Detector::Idt => idt(&g, params.dispersion_threshold_deg, params.min_duration_s),
            };
            let (runs, merged) =
                merge(&g, runs, params.merge_max_gap_s, params.merge_max_angle_deg);
            counts.merged += merged;
            for (first, last) in runs {
                let fix = Fixation {
                    subject: subject as u32,
                    first: g.at[first],
                    last: g.at[last],
                    t_start: g.t[first],
                    t_end: g.t[last],
                    samples: last - first + 1,
                };
                if fix.duration_s() < params.min_duration_s {
                    counts.dropped_short += 1;
                    continue;
                }
                let t = 0.5 * (fix.t_start + fix.t_end);
                out.samples
                    .push(fixation_sample(recording, &g.at[first..=last], index, t));
                index += 1;
                durations.push(fix.duration_s());
                counts.samples_in_fixations += fix.samples;
                fixations.push(fix);
            }
        }
    }
    counts.fixations = fixations.len();
    counts.total_duration_s = durations.iter().fold(0.0, |a, d| a + d);
    if !durations.is_empty() {
        counts.mean_duration_s = counts.total_duration_s / durations.len() as f64;
    }
    Fixations {
        fixations,
        recording: out,
        durations,
        counts,
    }
}

#[cfg(test)]
#[path = "fixations_tests.rs"]
mod tests;

//! The self-check of a conversion: what was read (samples, valid share and why the rest are
//! invalid, rate, repeated head poses) and whether it can be right (gaze against the head's
//! forward axis, eye-to-head distance, time order). Printed by every conversion, recorded as
//! JSON beside its output; its warnings name the likely cause and what to try.

use serde::Serialize;

use super::Converted;
use crate::{Frame, SampleGaze};

/// A median gaze-to-head angle above this is implausible (people turn the head, not the eyes,
/// beyond ~25 deg).
pub const MAX_MEDIAN_GAZE_HEAD_DEG: f64 = 40.0;
/// An eye further than this from the head's reference point is implausible.
pub const MAX_EYE_HEAD_M: f64 = 0.20;

/// A head pose's exact bits, to find repeats.
type PoseKey = ([f64; 3], [f64; 4]);

/// Median and 95th percentile.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    pub median: f64,
    pub p95: f64,
}

impl Spread {
    fn of(mut v: Vec<f64>) -> Option<Spread> {
        if v.is_empty() {
            return None;
        }
        v.sort_unstable_by(f64::total_cmp);
        Some(Spread {
            median: quantile(&v, 0.5),
            p95: quantile(&v, 0.95),
        })
    }
}

/// The `q` quantile of sorted, non-empty values: the nearest rank (the upper of two middles).
pub(crate) fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Invalid samples of one reason.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Reason {
    pub reason: String,
    pub samples: u64,
}

/// The self-check report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SelfCheck {
    /// How the log was read (`profile NAME`, `--from FORMAT`).
    pub source: String,
    pub samples: u64,
    /// Samples flagged valid with a finite ray.
    pub usable: u64,
    pub usable_share: f64,
    pub invalid: Vec<Reason>,
    /// 1 / the median positive time step.
    pub rate_hz: Option<f64>,
    /// Share of consecutive samples whose head pose repeats exactly (a pose logged per render
    /// frame, gaze per tracker callback).
    pub repeated_head_poses: Option<f64>,
    /// Angle between the world gaze and the head's forward axis, degrees.
    pub gaze_head_angle_deg: Option<Spread>,
    /// Eye (ray origin) to head reference point, metres.
    pub eye_head_distance_m: Option<Spread>,
    pub notes: Vec<String>,
    pub warnings: Vec<String>,
}

impl SelfCheck {
    pub fn of(c: &Converted, source: &str) -> SelfCheck {
        let rec = &c.recording;
        let frame = c.handedness;
        let mut usable = 0u64;
        let mut flagged = 0u64;
        let mut unusable = 0u64;
        let mut steps = Vec::new();
        let (mut pairs, mut repeats) = (0u64, 0u64);
        let mut angles = Vec::new();
        let mut distances = Vec::new();
        let mut previous: Option<(u32, f64, Option<PoseKey>)> = None;
        for (i, s) in rec.samples.iter().enumerate() {
            let head = match &s.gaze {
                SampleGaze::Head {
                    head_position,
                    head_rotation,
                    ..
                } => Some((*head_position, *head_rotation)),
                SampleGaze::World(_) => c.head_poses.get(i).copied(),
            };
            let key = head
                .filter(|(p, q)| p.is_finite() && q.is_finite())
                .map(|(p, q)| (p.to_array(), q.to_array()));
            if let Some((subject, t, prev_key)) = previous {
                if subject == s.subject {
                    let dt = s.t - t;
                    if dt > 0.0 && dt.is_finite() {
                        steps.push(dt);
                    }
                    if let (Some(a), Some(b)) = (prev_key, key) {
                        // Two eyes of one row share their pose: compare rows, not eyes.
                        if dt != 0.0 {
                            pairs += 1;
                            repeats += u64::from(a == b);
                        }
                    }
                }
            }
            previous = Some((s.subject, s.t, key));
            if !s.valid {
                flagged += 1;
                continue;
            }
            let Some(ray) = s.usable_ray() else {
                unusable += 1;
                continue;
            };
            usable += 1;
            let (Some(frame), Some((p, q))) = (frame, head) else {
                continue;
            };
            let n = q.length();
            if !(p.is_finite() && n.is_finite() && n > 1e-9) {
                continue;
            }
            let forward = (q / n) * frame.forward();
            angles.push(ray.direction.angle_between(forward).to_degrees());
            distances.push(ray.origin.distance(p));
        }
        let mut invalid: Vec<Reason> = c
            .invalid_reasons
            .iter()
            .map(|(reason, samples)| Reason {
                reason: reason.clone(),
                samples: *samples,
            })
            .collect();
        let explained: u64 = invalid.iter().map(|r| r.samples).sum();
        if flagged > explained {
            invalid.push(Reason {
                reason: "flagged invalid in the log".into(),
                samples: flagged - explained,
            });
        }
        if unusable > 0 {
            invalid.push(Reason {
                reason: "flagged valid but the ray is empty, NaN or zero".into(),
                samples: unusable,
            });
        }
        invalid.sort_by(|a, b| b.samples.cmp(&a.samples).then(a.reason.cmp(&b.reason)));
        let samples = rec.samples.len() as u64;
        let mut check = SelfCheck {
            source: source.to_string(),
            samples,
            usable,
            usable_share: if samples > 0 {
                usable as f64 / samples as f64
            } else {
                0.0
            },
            invalid,
            rate_hz: Spread::of(steps).map(|s| 1.0 / s.median),
            repeated_head_poses: (pairs > 0).then(|| repeats as f64 / pairs as f64),
            gaze_head_angle_deg: Spread::of(angles),
            eye_head_distance_m: Spread::of(distances),
            notes: c.notes.clone(),
            warnings: Vec::new(),
        };
        check.warnings = check.warn(c.time_backwards.as_deref(), frame);
        check
    }

    // === Warnings: what cannot be right, its likely cause, what to try
    fn warn(&self, backwards: Option<&str>, frame: Option<Frame>) -> Vec<String> {
        let mut w = Vec::new();
        if self.samples > 0 && self.usable == 0 {
            w.push("no sample is usable: check the validity condition's values ([gaze] valid) against the log's (see the reasons above)".to_string());
        }
        if let Some(a) = self
            .gaze_head_angle_deg
            .filter(|a| a.median > MAX_MEDIAN_GAZE_HEAD_DEG)
        {
            let frame = frame.map_or_else(|| "?".into(), |f| f.name());
            w.push(format!(
                "the gaze is a median {:.0} deg from the head's forward axis (frame {frame}); people rarely look more than ~25 deg off it. Likely cause: the gaze vectors' frame is not the head's (try [gaze] frame = \"sranipal\", \"unity\" or \"openxr\", or the other handedness), or the head rotation is read wrong (Euler order: Unity's eulerAngles is order = \"ZXY\"; quaternion columns must be listed x, y, z, w)",
                a.median
            ));
        }
        if let Some(d) = self
            .eye_head_distance_m
            .filter(|d| d.median > MAX_EYE_HEAD_M)
        {
            w.push(format!(
                "the eyes are a median {:.2} m from the head's reference point (at most ~0.1 m is plausible). Likely cause: a unit ([gaze] unit = \"mm\" or \"cm\" for eye origins, [head] unit for the head position), or origins already in the world (space = \"world\")",
                d.median
            ));
        }
        if let Some(b) = backwards {
            w.push(format!("{b}. Likely cause: rows out of order or several recordings in one file (sort them or split by [subject] column), or the wrong [time] column or unit"));
        }
        w
    }

    /// The report as printed: one line per fact, then the warnings.
    pub fn report(&self) -> String {
        let mut s = format!(
            "self-check ({}): {} samples, {} usable ({:.1}%)",
            self.source,
            self.samples,
            self.usable,
            100.0 * self.usable_share
        );
        if let Some(r) = self.rate_hz {
            s += &format!(", {r:.1} Hz");
        }
        s.push('\n');
        for r in self.invalid.iter().take(8) {
            s += &format!("  invalid: {} samples: {}\n", r.samples, r.reason);
        }
        if self.invalid.len() > 8 {
            s += &format!(
                "  invalid: ... {} more reasons (see the JSON)\n",
                self.invalid.len() - 8
            );
        }
        if let Some(r) = self.repeated_head_poses {
            s += &format!(
                "  repeated head poses: {:.1}% of consecutive samples\n",
                100.0 * r
            );
        }
        if let Some(a) = self.gaze_head_angle_deg {
            s += &format!(
                "  gaze to head forward: median {:.1} deg, p95 {:.1} deg\n",
                a.median, a.p95
            );
        }
        if let Some(d) = self.eye_head_distance_m {
            s += &format!(
                "  eye to head: median {:.3} m, p95 {:.3} m\n",
                d.median, d.p95
            );
        }
        for n in &self.notes {
            s += &format!("  note: {n}\n");
        }
        for w in &self.warnings {
            s += &format!("  warning: {w}\n");
        }
        s
    }

    /// Under `--strict`, warnings are an error naming `path`.
    pub fn strict(&self, path: &std::path::Path) -> Result<(), crate::GazeError> {
        if self.warnings.is_empty() {
            return Ok(());
        }
        Err(crate::GazeError::Check {
            path: path.to_path_buf(),
            message: format!(
                "--strict: the self-check failed, nothing written:\n  {}",
                self.warnings.join("\n  ")
            ),
        })
    }
}

//! One observer's trial: standing point, head motion, fixations, saccades, blinks and tracker
//! noise, sample by sample.

use std::f64::consts::TAU;

use glam::{DMat3, DQuat, DVec3, EulerRot};
use meshgaze_gaze::MeshPose;
use meshgaze_gaze::{GazeSample, SampleGaze, Scene};
use meshgaze_mesh::Mesh;
use meshgaze_sampling::Caster;
use rand::Rng;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64Mcg;

use crate::truth::{face_weights, point_in_triangle, FaceSampler};
use crate::{rng, Fixation, SimulateError, SimulatorParams, TargetSource, STREAM_OBSERVER};

/// Samples between two progress reports of one observer.
const PROGRESS_EVERY: u64 = 256;

/// A smooth bounded signal in [-1, 1]: three sinusoids of random frequency and phase whose
/// amplitudes add up to 1.
struct Wobble {
    terms: [(f64, f64, f64); 3],
}

impl Wobble {
    fn draw(rng: &mut Pcg64Mcg, min_hz: f64, max_hz: f64) -> Wobble {
        let mut terms = [(0.0, 0.0, 0.0); 3];
        for term in &mut terms {
            *term = (
                rng.random_range(0.2..1.0),
                TAU * rng.random_range(min_hz..max_hz),
                rng.random_range(0.0..TAU),
            );
        }
        let sum: f64 = terms.iter().map(|t| t.0).sum();
        for term in &mut terms {
            term.0 /= sum;
        }
        Wobble { terms }
    }

    fn at(&self, t: f64) -> f64 {
        self.terms
            .iter()
            .map(|&(a, w, p)| a * (w * t + p).sin())
            .sum()
    }
}

/// What is fixed for one observer for the whole trial.
struct Observer {
    /// Standing head point (world, metres) before sway.
    stand: DVec3,
    sway: [Wobble; 3],
    jitter: [Wobble; 3],
    /// Calibration error: a constant rotation of the measured gaze in the head frame.
    bias: DQuat,
}

/// The part of a trial the eye is in.
#[derive(Clone, Copy)]
enum Segment {
    Fixation {
        target: DVec3,
        end: f64,
    },
    Saccade {
        from: DVec3,
        to: DVec3,
        start: f64,
        end: f64,
    },
}

/// What one observer produced.
pub(crate) struct Output {
    pub samples: Vec<GazeSample>,
    pub fixations: Vec<Fixation>,
}

/// Everything shared by all observers: the mesh, its samplers and the scene.
pub(crate) struct World<'a> {
    mesh: &'a Mesh,
    scene: &'a Scene,
    params: &'a SimulatorParams,
    diagonal: f64,
    normals: Vec<DVec3>,
    truth: FaceSampler,
    area: FaceSampler,
    /// AABB centre in the mesh frame.
    centre: DVec3,
    /// Hit-distance tolerance of the visibility test, mesh units.
    tolerance: f64,
}

/// A chosen target.
#[derive(Clone, Copy)]
struct Target {
    point: DVec3,
    face: u32,
    source: TargetSource,
}

/// Minimum-jerk position profile on [0, 1]: the bell-shaped velocity of real saccades.
fn minimum_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// Spherical interpolation between unit vectors.
fn slerp(a: DVec3, b: DVec3, s: f64) -> DVec3 {
    let cos = a.dot(b).clamp(-1.0, 1.0);
    let angle = cos.acos();
    if angle < 1e-9 {
        return b;
    }
    let sin = angle.sin();
    if sin < 1e-9 {
        // Opposite directions (cannot happen for targets on a mesh in front): go linearly.
        return (a * (1.0 - s) + b * s).normalize_or(b);
    }
    (a * ((1.0 - s) * angle).sin() + b * (s * angle).sin()) / sin
}

/// The head orientation looking from `head` at `aim` with world +y up (head frame: x right, y up,
/// -z forward).
fn look_at(head: DVec3, aim: DVec3) -> DQuat {
    let forward = (aim - head).normalize_or(DVec3::NEG_Z);
    let mut right = forward.cross(DVec3::Y);
    if right.length_squared() < 1e-12 {
        right = DVec3::X;
    }
    let right = right.normalize();
    let up = right.cross(forward);
    DQuat::from_mat3(&DMat3::from_cols(right, up, -forward)).normalize()
}

impl<'a> World<'a> {
    pub(crate) fn new(
        mesh: &'a Mesh,
        truth: &[f32],
        diagonal: f64,
        scene: &'a Scene,
        params: &'a SimulatorParams,
    ) -> Result<World<'a>, SimulateError> {
        let mut degenerate = vec![false; mesh.faces.len()];
        for f in mesh.degenerate_faces() {
            degenerate[f as usize] = true;
        }
        let areas = mesh.face_areas();
        let area = FaceSampler::new(
            areas
                .iter()
                .zip(&degenerate)
                .map(|(&a, &d)| if d { 0.0 } else { a }),
        )
        .ok_or_else(|| SimulateError::NoVisibleFace {
            reason: "every face of the mesh is degenerate (zero area)".into(),
        })?;
        let truth = FaceSampler::new(face_weights(mesh, truth, &areas, &degenerate).into_iter())
            .ok_or(SimulateError::TruthZeroOnFaces)?;
        let (lo, hi) = mesh.aabb();
        Ok(World {
            mesh,
            scene,
            params,
            diagonal,
            normals: mesh.face_normals().iter().map(|n| n.as_dvec3()).collect(),
            truth,
            area,
            centre: ((lo + hi) * 0.5).as_dvec3(),
            tolerance: 1e-3 * diagonal,
        })
    }

    fn pose(&self, name: &str, t: f64) -> MeshPose {
        self.scene
            .pose(self.scene.yaw_deg(name, t, None), self.diagonal)
    }

    fn draw_observer(&self, rng: &mut Pcg64Mcg) -> Result<Observer, SimulateError> {
        let p = self.params;
        let [d0, d1] = p.distance_m;
        let half = 0.5 * p.area_m;
        // Uniform over the part of the annulus inside the square, by rejection.
        let mut stand = None;
        for _ in 0..100_000 {
            let r = (d0 * d0 + rng.random::<f64>() * (d1 * d1 - d0 * d0)).sqrt();
            let a = rng.random_range(0.0..TAU);
            let (x, z) = (r * a.cos(), r * a.sin());
            if x.abs() <= half && z.abs() <= half {
                stand = Some((x, z));
                break;
            }
        }
        let (x, z) = stand.ok_or(SimulateError::BadParam {
            name: "distance_m",
            message: format!(
                "the distance range [{d0}, {d1}] m barely overlaps the {} m square: no standing point found",
                p.area_m
            ),
        })?;
        let z_height: f64 = rng.sample(StandardNormal);
        let height = p.eye_height_m + p.eye_height_sd_m * z_height.clamp(-3.0, 3.0);
        let sway = [(); 3].map(|_| Wobble::draw(rng, 0.05, 0.4));
        let jitter = [(); 3].map(|_| Wobble::draw(rng, 0.1, 0.6));
        let sigma = p.calibration_error_deg.to_radians();
        let (by, bp): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
        Ok(Observer {
            stand: DVec3::new(x, height, z),
            sway,
            jitter,
            bias: DQuat::from_euler(EulerRot::YXZ, sigma * by, sigma * bp, 0.0),
        })
    }

    /// Per-sample invalid flags: blinks of uniform duration separated by exponential gaps, with
    /// mean blink / (mean blink + mean gap) = `invalid_fraction`.
    fn draw_blinks(&self, rng: &mut Pcg64Mcg, n: usize) -> Vec<bool> {
        let p = self.params;
        let mut invalid = vec![false; n];
        if p.invalid_fraction <= 0.0 {
            return invalid;
        }
        let [b0, b1] = p.blink_ms.map(|v| v * 1e-3);
        let mean_blink = 0.5 * (b0 + b1);
        let mean_gap = mean_blink * (1.0 - p.invalid_fraction) / p.invalid_fraction;
        let end = n as f64 / p.rate_hz;
        let mut t = 0.0;
        loop {
            t += -mean_gap * (1.0 - rng.random::<f64>()).ln();
            if t >= end {
                break;
            }
            let d = if b1 > b0 {
                rng.random_range(b0..=b1)
            } else {
                b0
            };
            let first = (t * p.rate_hz).ceil() as usize;
            let last = (((t + d) * p.rate_hz).ceil() as usize).min(n);
            for flag in invalid.iter_mut().take(last).skip(first) {
                *flag = true;
            }
            t += d;
        }
        invalid
    }

    fn head_position(&self, o: &Observer, t: f64) -> DVec3 {
        let s = self.params.head_sway_m;
        o.stand
            + DVec3::new(
                s * o.sway[0].at(t),
                0.5 * s * o.sway[1].at(t),
                s * o.sway[2].at(t),
            )
    }

    fn head_rotation(&self, o: &Observer, head: DVec3, aim: DVec3, t: f64) -> DQuat {
        let j = self.params.head_rotation_jitter_deg.to_radians();
        let jitter = DQuat::from_euler(
            EulerRot::YXZ,
            j * o.jitter[0].at(t),
            j * o.jitter[1].at(t),
            0.5 * j * o.jitter[2].at(t),
        );
        (look_at(head, aim) * jitter).normalize()
    }

    fn eye(&self, head: DVec3, rotation: DQuat) -> DVec3 {
        head + rotation * DVec3::from(self.params.eye_offset_m)
    }

    /// If `point` on `face` is visible from `eye` (both mesh frame) and faces it, the cosine of
    /// the view angle to the face normal.
    fn visible(&self, caster: &Caster, eye: DVec3, point: DVec3, face: u32) -> Option<f64> {
        let to_eye = eye - point;
        let dist = to_eye.length();
        if dist.is_nan() || dist <= 1e-12 {
            return None;
        }
        let mut cos = self.normals[face as usize].dot(to_eye) / dist;
        if self.params.double_sided {
            cos = cos.abs();
        }
        if cos <= self.params.min_view_cos {
            return None;
        }
        let hit = caster.closest_hit(eye, -to_eye / dist)?;
        (hit.face == face || (hit.t as f64 - dist).abs() <= self.tolerance).then_some(cos)
    }

    /// A visible target seen from `eye` (mesh frame): truth-weighted, else area-weighted (both
    /// thinned by the foreshortening preference), else the first hit of a random ray into the
    /// bounding sphere; `None` if all fail.
    fn choose_target(&self, caster: &Caster, rng: &mut Pcg64Mcg, eye: DVec3) -> Option<Target> {
        let tries = self.params.target_tries;
        for (sampler, source) in [
            (&self.truth, TargetSource::Truth),
            (&self.area, TargetSource::Area),
        ] {
            for _ in 0..tries {
                let face = sampler.draw(rng);
                let point = point_in_triangle(rng, self.mesh.triangle(face));
                let Some(cos) = self.visible(caster, eye, point, face as u32) else {
                    continue;
                };
                let exponent = self.params.view_cos_exponent;
                if exponent == 0.0 || rng.random::<f64>() < cos.powf(exponent) {
                    return Some(Target {
                        point,
                        face: face as u32,
                        source,
                    });
                }
            }
        }
        let radius = 0.5 * self.diagonal;
        for _ in 0..4 * tries {
            // A uniform point in the bounding ball.
            let q = loop {
                let v = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                );
                if v.length_squared() <= 1.0 {
                    break self.centre + v * radius;
                }
            };
            let Some(dir) = (q - eye).try_normalize() else {
                continue;
            };
            if let Some(hit) = caster.closest_hit(eye, dir) {
                let point = eye + dir * hit.t as f64;
                if self.visible(caster, eye, point, hit.face).is_some() {
                    return Some(Target {
                        point,
                        face: hit.face,
                        source: TargetSource::Ray,
                    });
                }
            }
        }
        None
    }

    fn fixation_duration(&self, rng: &mut Pcg64Mcg) -> f64 {
        let p = self.params;
        let z: f64 = rng.sample(StandardNormal);
        let ms = (p.fixation_median_ms.ln() + p.fixation_log_sigma * z).exp();
        ms.clamp(p.fixation_range_ms[0], p.fixation_range_ms[1]) * 1e-3
    }

    fn saccade_duration(&self, amplitude_deg: f64) -> f64 {
        let p = self.params;
        let ms = p.saccade_ms[0] + p.saccade_ms_per_deg * amplitude_deg;
        ms.clamp(p.saccade_ms[0], p.saccade_ms[1]) * 1e-3
    }

    /// Simulates observer `k` (named `name`), reporting progress every few hundred samples.
    pub(crate) fn run(
        &self,
        caster: &Caster,
        k: usize,
        name: &str,
        progress: &(dyn Fn(u64) + Sync),
    ) -> Result<Output, SimulateError> {
        let p = self.params;
        let mut rng = rng::stream(p.seed, k as u64, STREAM_OBSERVER);
        let o = self.draw_observer(&mut rng)?;
        let n = p.samples_per_observer();
        let invalid = self.draw_blinks(&mut rng, n);
        let dt = 1.0 / p.rate_hz;
        let end_t = n as f64 * dt;
        let noise = p.tracker_noise_deg.to_radians();
        let offset = DVec3::from(p.eye_offset_m);
        let subject = k as u32;

        // Head state at t = 0, aiming at the mesh centre.
        let pose0 = self.pose(name, 0.0);
        let head0 = self.head_position(&o, 0.0);
        let mut aim = pose0.mesh_to_world(self.centre);
        let eye0 = self.eye(head0, self.head_rotation(&o, head0, aim, 0.0));
        let first = self
            .choose_target(caster, &mut rng, to_mesh(&pose0, eye0))
            .ok_or_else(|| SimulateError::NoVisibleFace {
                reason: format!(
                    "observer {name} at t = 0 s sees no face turned towards the eye; if the mesh's faces point inwards, set double_sided = true"
                ),
            })?;
        let mut fixations = vec![Fixation {
            subject,
            start_t: 0.0,
            duration_s: self.fixation_duration(&mut rng),
            saccade_s: 0.0,
            target: first.point,
            face: first.face,
            source: first.source,
        }];
        let mut segment = Segment::Fixation {
            target: first.point,
            end: fixations[0].duration_s,
        };
        let alpha = if p.head_lag_s > 0.0 {
            1.0 - (-dt / p.head_lag_s).exp()
        } else {
            1.0
        };

        let mut previous_rotation = DQuat::IDENTITY;
        let mut samples = Vec::with_capacity(n);
        let mut unreported = 0u64;
        for (i, &blink) in invalid.iter().enumerate() {
            let t = i as f64 * dt;
            // Advance through the segments that ended by t.
            loop {
                match segment {
                    Segment::Fixation { target, end } if t >= end => {
                        let pose = self.pose(name, end);
                        let head = self.head_position(&o, end);
                        let eye = self.eye(head, self.head_rotation(&o, head, aim, end));
                        let next = self
                            .choose_target(caster, &mut rng, to_mesh(&pose, eye))
                            .unwrap_or(Target {
                                point: target,
                                face: fixations.last().map_or(0, |f| f.face),
                                source: TargetSource::Repeat,
                            });
                        let a = (pose.mesh_to_world(target) - eye).normalize_or(DVec3::NEG_Z);
                        let b = (pose.mesh_to_world(next.point) - eye).normalize_or(a);
                        let amplitude = a.dot(b).clamp(-1.0, 1.0).acos().to_degrees();
                        let saccade = self.saccade_duration(amplitude);
                        let duration = self.fixation_duration(&mut rng);
                        fixations.push(Fixation {
                            subject,
                            start_t: end + saccade,
                            duration_s: duration,
                            saccade_s: saccade,
                            target: next.point,
                            face: next.face,
                            source: next.source,
                        });
                        segment = Segment::Saccade {
                            from: target,
                            to: next.point,
                            start: end,
                            end: end + saccade,
                        };
                    }
                    Segment::Saccade { to, end, .. } if t >= end => {
                        let duration = fixations.last().map_or(0.0, |f| f.duration_s);
                        segment = Segment::Fixation {
                            target: to,
                            end: end + duration,
                        };
                    }
                    _ => break,
                }
            }

            let pose = self.pose(name, t);
            let head = self.head_position(&o, t);
            let intended = match segment {
                Segment::Fixation { target, .. } => target,
                Segment::Saccade { to, .. } => to,
            };
            let centre = pose.mesh_to_world(self.centre);
            let goal = centre.lerp(pose.mesh_to_world(intended), p.head_follow);
            aim += (goal - aim) * alpha;
            let mut rotation = self.head_rotation(&o, head, aim, t);
            // Keep the quaternion's sign continuous from sample to sample, as trackers do.
            if rotation.dot(previous_rotation) < 0.0 {
                rotation = -rotation;
            }
            previous_rotation = rotation;
            let eye = head + rotation * offset;
            let towards = |m: DVec3| (pose.mesh_to_world(m) - eye).normalize_or(DVec3::NEG_Z);
            let world_dir = match segment {
                Segment::Fixation { target, .. } => towards(target),
                Segment::Saccade {
                    from,
                    to,
                    start,
                    end,
                } => slerp(
                    towards(from),
                    towards(to),
                    minimum_jerk((t - start) / (end - start)),
                ),
            };
            // The tracker measures the eye in the head: calibration offset, then noise.
            let local = o.bias * (rotation.inverse() * world_dir);
            let (ea, eb): (f64, f64) = (rng.sample(StandardNormal), rng.sample(StandardNormal));
            let (u, v) = local.any_orthonormal_pair();
            let measured = (local + u * (noise * ea).tan() + v * (noise * eb).tan()).normalize();
            let valid = !blink;
            samples.push(GazeSample {
                subject,
                index: i as u32,
                t,
                valid,
                gaze: SampleGaze::Head {
                    head_position: head,
                    head_rotation: rotation,
                    eye_offset: offset,
                    gaze: if valid { measured } else { DVec3::NAN },
                },
                model_yaw_deg: None,
                stimulus: None,
            });
            unreported += 1;
            if unreported == PROGRESS_EVERY {
                progress(unreported);
                unreported = 0;
            }
        }
        if unreported > 0 {
            progress(unreported);
        }
        // Keep only fixations that start within the trial, cut at its end.
        fixations.retain(|f| f.start_t < end_t);
        for f in &mut fixations {
            f.duration_s = f.duration_s.min(end_t - f.start_t);
        }
        Ok(Output { samples, fixations })
    }
}

/// A world point in the mesh frame of `pose`.
fn to_mesh(pose: &MeshPose, world: DVec3) -> DVec3 {
    pose.rotation.inverse() * (world - pose.translation) / pose.scale
}

//! The state of a live session: per stimulus, the recording so far and its running hits per
//! face, parity and subject ([`RunningHits`], the per-sample step of `meshgaze sample`), the
//! rays cast (for the alignment report) and a rolling miss rate; and over all stimuli, the
//! whole recording in arrival order and what was dropped.

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use meshgaze_gaze::{GazeSample, MeshRay, Recording, Scene};
use meshgaze_mesh::{io::LoadOptions, PreparedMesh};
use meshgaze_sampling::{
    acquisition_summary, AlignmentReport, Caster, RayCounts, RunningHits, SamplingParams,
    SamplingSummary, SpatialOrder,
};
use serde::Serialize;

use crate::protocol::{Malformed, WireSample};

/// One mesh as the session casts against it: the prepared mesh, its BVH and the scene that
/// places it.
pub struct StimulusMesh {
    pub mesh_path: PathBuf,
    /// How the file was read (the viewer reads it again the same way).
    pub load: LoadOptions,
    pub prepared: PreparedMesh,
    pub caster: Caster,
    pub scene: Scene,
    pub scene_path: Option<PathBuf>,
}

/// Where samples go: the mesh of samples without a stimulus (`--mesh`), and each stimulus's
/// mesh (its `[stimuli.NAME]` section, or `--mesh` when the scene has no sections).
pub struct Routes {
    pub default: Option<Arc<StimulusMesh>>,
    pub stimuli: BTreeMap<String, Arc<StimulusMesh>>,
    /// Stimuli not in `stimuli` go to `default` (a scene without sections).
    pub any_stimulus_to_default: bool,
}

impl Routes {
    fn route(&self, stimulus: Option<&str>) -> Option<&Arc<StimulusMesh>> {
        match stimulus {
            None => self.default.as_ref(),
            Some(name) => match self.stimuli.get(name) {
                Some(m) => Some(m),
                None if self.any_stimulus_to_default => self.default.as_ref(),
                None => None,
            },
        }
    }
}

/// The window of the rolling miss rate.
pub const MISS_WINDOW: Duration = Duration::from_secs(5);
/// Above this share of rays missing the mesh over [`MISS_WINDOW`], the status warns.
pub const MISS_WARNING: f64 = 0.5;

/// One stimulus's share of the session: what `meshgaze sample --stimulus NAME` would see of
/// the recording so far (subjects in order of first appearance, samples numbered per subject).
pub struct Part {
    pub stimulus: Option<String>,
    pub mesh: Arc<StimulusMesh>,
    pub recording: Recording,
    numbers: Numbering,
    pub running: RunningHits,
    pub rays: Vec<MeshRay>,
    /// The mesh's AABB diagonal (for the scene's `mesh_size`), computed once.
    diagonal: f64,
    /// The order in which a batch of this part's samples is cast.
    spatial: SpatialOrder,
    /// (arrival, rays cast, rays hit) of the samples of the last [`MISS_WINDOW`].
    window: VecDeque<(Instant, u64, u64)>,
}

impl Part {
    fn new(stimulus: Option<String>, mesh: Arc<StimulusMesh>, params: &SamplingParams) -> Part {
        let running = RunningHits::new(&mesh.prepared.mesh, params);
        Part {
            diagonal: mesh.prepared.mesh.aabb_diagonal() as f64,
            spatial: SpatialOrder::new(&mesh.prepared.mesh),
            recording: Recording {
                stimuli: stimulus.iter().cloned().collect(),
                ..Recording::default()
            },
            stimulus,
            mesh,
            numbers: Numbering::default(),
            running,
            rays: Vec::new(),
            window: VecDeque::new(),
        }
    }

    /// Appends one sample, numbered as `meshgaze sample` would number it at this place in a
    /// file; returns its gaze ray, to be cast by [`Part::cast`] (none for an invalid sample).
    fn number(&mut self, w: &WireSample) -> Option<MeshRay> {
        let (subject, index) = self.numbers.next(&mut self.recording.subjects, &w.subject);
        let sample = w.gaze_sample(subject, index, self.stimulus.as_ref().map(|_| 0));
        // The ray through the one code path `sample` uses: a one-sample recording of this
        // subject (so the per-subject turntable start applies).
        let one = Recording {
            subjects: vec![w.subject.clone()],
            samples: vec![GazeSample {
                subject: 0,
                ..sample.clone()
            }],
            stimuli: Vec::new(),
        };
        self.recording.samples.push(sample);
        let mut ray = one.mesh_rays(&self.mesh.scene, self.diagonal).pop()?;
        ray.subject = subject;
        ray.index = index;
        self.rays.push(ray);
        Some(ray)
    }

    /// Casts numbered samples into the running hits, in [`SpatialOrder`] (the sums do not
    /// depend on the order); calls `done(k, counts)` for `rays[k]` as soon as it is cast.
    fn cast(
        &mut self,
        rays: &[MeshRay],
        params: &SamplingParams,
        mut done: impl FnMut(usize, RayCounts),
    ) {
        let caster = &self.mesh.caster;
        let order: Vec<u32> = if rays.len() > 1 {
            self.spatial.order(caster, rays)
        } else {
            (0..rays.len() as u32).collect()
        };
        for k in order {
            let k = k as usize;
            done(k, self.running.add(caster, &rays[k], params));
        }
    }

    /// Counts a cast sample received at `now` in the rolling miss rate.
    fn note(&mut self, now: Instant, c: RayCounts) {
        self.window.push_back((now, c.rays_cast, c.rays_hit));
        while self
            .window
            .front()
            .is_some_and(|(t, _, _)| now.duration_since(*t) > MISS_WINDOW)
        {
            self.window.pop_front();
        }
    }

    /// The `summary.json` numbers of the hits so far, as `meshgaze sample` reports them.
    pub fn summary(&self, params: &SamplingParams) -> SamplingSummary {
        let m = &self.mesh;
        acquisition_summary(
            &m.prepared.mesh,
            &self.recording,
            &m.scene,
            params,
            &self.rays,
            self.running.counts,
            &self.running.hits,
        )
    }

    /// Rays cast and missed over the last [`MISS_WINDOW`].
    fn window_counts(&self) -> (u64, u64) {
        self.window
            .iter()
            .fold((0, 0), |(c, m), &(_, cast, hit)| (c + cast, m + cast - hit))
    }

    /// This part's line of the status report.
    fn status(&self) -> PartStatus {
        let (cast, missed) = self.window_counts();
        let miss_rate = if cast == 0 {
            0.0
        } else {
            missed as f64 / cast as f64
        };
        let mut warnings = Vec::new();
        if cast > 0 && miss_rate > MISS_WARNING {
            warnings.push(format!(
                "{:.0}% of the rays of the last {} s missed the mesh: calibration lost, or the mesh misplaced (check the scene)",
                100.0 * miss_rate,
                MISS_WINDOW.as_secs()
            ));
        }
        let counts = self.running.counts;
        PartStatus {
            stimulus: self.stimulus.clone(),
            subjects: self.recording.subjects.clone(),
            samples: self.recording.samples.len() as u64,
            samples_cast: counts.samples_cast,
            rays_cast: counts.rays_cast,
            rays_kept: counts.rays_kept,
            coverage: self.running.coverage(),
            miss_rate_window: miss_rate,
            warnings,
        }
    }
}

/// Subjects numbered in order of first appearance and samples per subject from 0, as the
/// canonical CSV reader numbers the rows of a file.
#[derive(Debug, Default)]
struct Numbering {
    ids: HashMap<String, u32>,
    counts: Vec<u32>,
}

impl Numbering {
    /// The (subject, index) of the next sample of `name`, appending a new subject to `names`.
    fn next(&mut self, names: &mut Vec<String>, name: &str) -> (u32, u32) {
        let subject = match self.ids.get(name) {
            Some(&k) => k,
            None => {
                let k = self.counts.len() as u32;
                self.ids.insert(name.to_string(), k);
                self.counts.push(0);
                names.push(name.to_string());
                k
            }
        };
        let index = self.counts[subject as usize];
        self.counts[subject as usize] += 1;
        (subject, index)
    }
}

/// One stimulus in the status report.
#[derive(Debug, Clone, Serialize)]
pub struct PartStatus {
    pub stimulus: Option<String>,
    pub subjects: Vec<String>,
    pub samples: u64,
    pub samples_cast: u64,
    pub rays_cast: u64,
    pub rays_kept: u64,
    pub coverage: f64,
    /// The share of rays that missed the mesh over the last [`MISS_WINDOW`].
    pub miss_rate_window: f64,
    pub warnings: Vec<String>,
}

/// Receive-to-hits latencies, in microseconds (quantiles to the 10 us bin above them).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Latency {
    pub samples: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// The whole session's status (`GET /status`, and printed on exit).
#[derive(Debug, Clone, Default, Serialize)]
pub struct Status {
    pub accepted: u64,
    /// Samples whose stimulus has no mesh (no `[stimuli.NAME]` section), or without a
    /// stimulus when there is no `--mesh`.
    pub unrouted: u64,
    /// Dropped messages by reason.
    pub malformed: BTreeMap<String, u64>,
    pub last_malformed: Option<String>,
    /// Binary records whose sequence number skipped ahead or went back (lost or reordered
    /// datagrams).
    pub sequence_gaps: u64,
    pub latency: Latency,
    pub snapshots: u64,
    pub last_snapshot: Option<PathBuf>,
    pub parts: Vec<PartStatus>,
}

impl Status {
    /// The session's end for the terminal: what was received and written, a line per part.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "stopped: {} samples accepted, {} without a mesh, {} malformed messages{}; {} snapshots, the last {}\n",
            self.accepted,
            self.unrouted,
            self.malformed.values().sum::<u64>(),
            if self.malformed.is_empty() {
                String::new()
            } else {
                format!(" ({:?})", self.malformed)
            },
            self.snapshots,
            self.last_snapshot
                .as_deref()
                .map_or("none".into(), |p| p.display().to_string())
        );
        for p in &self.parts {
            s += &format!(
                "{}: {} samples of {} subjects, {} rays kept, coverage {:.2}%\n",
                p.stimulus.as_deref().unwrap_or("(no stimulus)"),
                p.samples,
                p.subjects.len(),
                p.rays_kept,
                100.0 * p.coverage
            );
        }
        s
    }
}

/// Everything received so far.
pub struct Session {
    pub params: SamplingParams,
    routes: Routes,
    /// Parts in order of first sample.
    pub parts: Vec<Part>,
    /// Every accepted sample in arrival order, with subjects and stimuli by name.
    pub all: Recording,
    all_numbers: Numbering,
    all_stimuli: HashMap<String, u32>,
    last_sequence: HashMap<(String, Option<String>), u32>,
    latencies: LatencyHistogram,
    pub status: Status,
}

/// Width of a latency bin, in microseconds.
const LATENCY_BIN_US: f64 = 10.0;
/// Bins up to one second; slower samples go in the last.
const LATENCY_BINS: usize = 100_000;

/// Receive-to-hits latencies in bins of [`LATENCY_BIN_US`]: constant time per sample and a
/// bounded scan per status, whatever the session's length.
#[derive(Debug, Clone)]
struct LatencyHistogram {
    bins: Vec<u64>,
    count: u64,
    max_us: f64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            bins: vec![0; LATENCY_BINS],
            count: 0,
            max_us: 0.0,
        }
    }
}

impl LatencyHistogram {
    fn add(&mut self, us: f64) {
        let bin = ((us / LATENCY_BIN_US) as usize).min(LATENCY_BINS - 1);
        self.bins[bin] += 1;
        self.count += 1;
        self.max_us = self.max_us.max(us);
    }

    /// The upper edge of the bin that holds quantile `p`.
    fn quantile_us(&self, p: f64) -> f64 {
        let rank = ((self.count as f64 * p).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, &n) in self.bins.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return ((i + 1) as f64 * LATENCY_BIN_US).min(self.max_us);
            }
        }
        self.max_us
    }

    fn summary(&self) -> Latency {
        Latency {
            samples: self.count,
            p50_us: self.quantile_us(0.5),
            p99_us: self.quantile_us(0.99),
            max_us: self.max_us,
        }
    }
}

impl Session {
    pub fn new(params: SamplingParams, routes: Routes) -> Session {
        Session {
            params,
            routes,
            parts: Vec::new(),
            all: Recording::default(),
            all_numbers: Numbering::default(),
            all_stimuli: HashMap::new(),
            last_sequence: HashMap::new(),
            latencies: LatencyHistogram::default(),
            status: Status::default(),
        }
    }

    /// Takes the samples of `batch` (messages in arrival order, each with the time it was
    /// received): each routed to its stimulus's part, numbered and recorded in arrival order,
    /// then cast part by part in [`SpatialOrder`], so that a batch of many participants'
    /// samples reuses what the cache holds; the hits are those of casting them one by one.
    pub fn accept_all(&mut self, batch: &[(Vec<WireSample>, Instant)]) {
        // === Route, number and record, in arrival order
        // Per part: its rays and, for each, when its sample was received.
        let mut pending: Vec<(Vec<MeshRay>, Vec<Instant>)> = Vec::new();
        for (samples, received) in batch {
            for w in samples {
                let Some(at) = self.part_of(w) else {
                    continue;
                };
                let ray = self.parts[at].number(w);
                self.record(w);
                self.status.accepted += 1;
                match ray {
                    Some(ray) => {
                        pending.resize_with(pending.len().max(at + 1), Default::default);
                        pending[at].0.push(ray);
                        pending[at].1.push(*received);
                    }
                    None => self.latencies.add(received.elapsed().as_secs_f64() * 1e6),
                }
            }
        }
        // === Cast, part by part
        for (at, (rays, received)) in pending.into_iter().enumerate() {
            let mut counts = vec![RayCounts::default(); rays.len()];
            let latencies = &mut self.latencies;
            self.parts[at].cast(&rays, &self.params, |k, c| {
                latencies.add(received[k].elapsed().as_secs_f64() * 1e6);
                counts[k] = c;
            });
            for (&t, c) in received.iter().zip(counts) {
                self.parts[at].note(t, c);
            }
        }
    }

    /// The part of `w`'s stimulus (made on its first sample), counting its sequence number;
    /// none for a sample without a mesh.
    fn part_of(&mut self, w: &WireSample) -> Option<usize> {
        let Some(mesh) = self.routes.route(w.stimulus.as_deref()).cloned() else {
            self.status.unrouted += 1;
            return None;
        };
        self.count_sequence(w);
        let found = self
            .parts
            .iter()
            .position(|p| p.stimulus == w.stimulus && Arc::ptr_eq(&p.mesh, &mesh));
        Some(found.unwrap_or_else(|| {
            self.parts
                .push(Part::new(w.stimulus.clone(), mesh, &self.params));
            self.parts.len() - 1
        }))
    }

    /// Counts a dropped message.
    pub fn reject(&mut self, why: &Malformed, source: &str) {
        *self
            .status
            .malformed
            .entry(why.kind().to_string())
            .or_default() += 1;
        self.status.last_malformed = Some(format!("{source}: {why}"));
    }

    fn count_sequence(&mut self, w: &WireSample) {
        let Some(seq) = w.sequence.filter(|&s| s != u32::MAX) else {
            return;
        };
        let key = (w.subject.clone(), w.stimulus.clone());
        if let Some(last) = self.last_sequence.insert(key, seq) {
            if seq != last.wrapping_add(1) {
                self.status.sequence_gaps += 1;
            }
        }
    }

    /// Appends the sample to the whole recording.
    fn record(&mut self, w: &WireSample) {
        let all = &mut self.all;
        let (subject, index) = self.all_numbers.next(&mut all.subjects, &w.subject);
        let stimulus = w.stimulus.as_ref().map(|name| {
            let next = all.stimuli.len() as u32;
            let k = *self.all_stimuli.entry(name.clone()).or_insert(next);
            if k == next {
                all.stimuli.push(name.clone());
            }
            k
        });
        all.samples.push(w.gaze_sample(subject, index, stimulus));
    }

    /// The status with the latencies and parts brought up to date.
    pub fn refresh_status(&mut self) -> &Status {
        self.status.parts = self.parts.iter().map(Part::status).collect();
        self.status.latency = self.latencies.summary();
        &self.status
    }

    /// The alignment report of each part, as `meshgaze sample` prints it.
    pub fn alignment(&self) -> Vec<(Option<String>, AlignmentReport)> {
        self.parts
            .iter()
            .map(|p| (p.stimulus.clone(), p.summary(&self.params).alignment))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_gaze::SampleGaze;

    /// A session over an icosphere at the origin, without a scene.
    fn sphere_session() -> Session {
        let prepared = PreparedMesh::procedural(meshgaze_mesh::procedural::icosphere(0.5, 4));
        let caster = Caster::new(&prepared.mesh);
        let mesh = Arc::new(StimulusMesh {
            mesh_path: PathBuf::from("icosphere"),
            load: LoadOptions::default(),
            prepared,
            caster,
            scene: Scene::default(),
            scene_path: None,
        });
        let routes = Routes {
            default: Some(mesh),
            stimuli: BTreeMap::new(),
            any_stimulus_to_default: true,
        };
        Session::new(SamplingParams::default(), routes)
    }

    /// `subjects` observers around the sphere, `ticks` samples each, interleaved as a live
    /// session receives them (every subject's sample of a tick, then the next tick); every
    /// seventh sample is flagged invalid.
    fn interleaved(subjects: usize, ticks: usize) -> Vec<WireSample> {
        let mut out = Vec::new();
        for tick in 0..ticks {
            for k in 0..subjects {
                let a = k as f64 * 2.4 + tick as f64 * 0.01;
                let origin = glam::DVec3::new(2.0 * a.cos(), 0.3 * (k % 3) as f64, 2.0 * a.sin());
                let aim = glam::DVec3::new(0.2 * (a * 3.0).sin(), 0.1 * (k as f64).cos(), 0.0);
                out.push(WireSample {
                    subject: format!("P{k:02}"),
                    stimulus: None,
                    sequence: Some(tick as u32),
                    t: tick as f64 / 90.0,
                    valid: (tick * subjects + k) % 7 != 3,
                    gaze: SampleGaze::World(meshgaze_gaze::Ray {
                        origin,
                        direction: (aim - origin).normalize(),
                    }),
                    model_yaw_deg: None,
                });
            }
        }
        out
    }

    #[test]
    fn a_batch_gives_the_hits_of_its_samples_one_by_one() {
        let samples = interleaved(12, 25);
        let now = Instant::now();
        let mut one_by_one = sphere_session();
        for w in &samples {
            one_by_one.accept_all(&[(vec![w.clone()], now)]);
        }
        let mut batched = sphere_session();
        // Messages of several samples, all queued at once.
        let messages: Vec<(Vec<WireSample>, Instant)> =
            samples.chunks(5).map(|c| (c.to_vec(), now)).collect();
        batched.accept_all(&messages);
        let (a, b) = (&one_by_one.parts[0], &batched.parts[0]);
        assert!(a.running.counts.rays_kept > 10_000, "the sphere is hit");
        assert!(a.running.hits == b.running.hits);
        assert_eq!(a.running.counts, b.running.counts);
        assert_eq!(a.rays, b.rays);
        assert_eq!(a.recording.samples, b.recording.samples);
        assert_eq!(a.recording.subjects, b.recording.subjects);
        assert_eq!(a.window, b.window);
        assert_eq!(one_by_one.all.samples, batched.all.samples);
        assert_eq!(one_by_one.status.accepted, samples.len() as u64);
        assert_eq!(batched.status.accepted, samples.len() as u64);
        assert_eq!(batched.latencies.count, samples.len() as u64);
        // The batch is cast in another order than it arrived in.
        let arrival: Vec<u32> = (0..b.rays.len() as u32).collect();
        assert_ne!(b.spatial.order(&b.mesh.caster, &b.rays), arrival);
    }

    #[test]
    fn latency_quantiles_come_from_the_bins() {
        let mut h = LatencyHistogram::default();
        assert_eq!(h.summary().p99_us, 0.0);
        for us in 1..=1000 {
            h.add(us as f64);
        }
        let s = h.summary();
        assert_eq!(s.samples, 1000);
        // The 500th smallest, 500 us, lies in bin [500, 510).
        assert_eq!(s.p50_us, 510.0);
        assert_eq!(s.p99_us, 1000.0);
        assert_eq!(s.max_us, 1000.0);
        h.add(5e6);
        assert_eq!(h.summary().max_us, 5e6);
        assert_eq!(h.bins[LATENCY_BINS - 1], 1);
    }
}

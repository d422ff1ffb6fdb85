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
    acquisition_summary, AlignmentReport, Caster, RunningHits, SamplingParams, SamplingSummary,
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
    /// (arrival, rays cast, rays hit) of the samples of the last [`MISS_WINDOW`].
    window: VecDeque<(Instant, u64, u64)>,
}

impl Part {
    fn new(stimulus: Option<String>, mesh: Arc<StimulusMesh>, params: &SamplingParams) -> Part {
        let running = RunningHits::new(&mesh.prepared.mesh, params);
        Part {
            diagonal: mesh.prepared.mesh.aabb_diagonal() as f64,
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

    /// Appends one sample and casts it as `meshgaze sample` would at this place in a file.
    fn add(&mut self, w: &WireSample, params: &SamplingParams, now: Instant) {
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
        let m = &self.mesh;
        self.recording.samples.push(sample);
        if let Some(mut ray) = one.mesh_rays(&m.scene, self.diagonal).pop() {
            ray.subject = subject;
            ray.index = index;
            let c = self.running.add(&m.caster, &ray, params);
            self.rays.push(ray);
            self.window.push_back((now, c.rays_cast, c.rays_hit));
        }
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

    /// Takes one sample received at `received`: routed to its stimulus's part, cast, counted.
    pub fn accept(&mut self, w: &WireSample, received: Instant) {
        let Some(mesh) = self.routes.route(w.stimulus.as_deref()).cloned() else {
            self.status.unrouted += 1;
            return;
        };
        self.count_sequence(w);
        let at = match self
            .parts
            .iter()
            .position(|p| p.stimulus == w.stimulus && Arc::ptr_eq(&p.mesh, &mesh))
        {
            Some(i) => i,
            None => {
                let part = Part::new(w.stimulus.clone(), mesh, &self.params);
                self.parts.push(part);
                self.parts.len() - 1
            }
        };
        self.parts[at].add(w, &self.params, received);
        self.record(w);
        self.status.accepted += 1;
        self.latencies.add(received.elapsed().as_secs_f64() * 1e6);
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

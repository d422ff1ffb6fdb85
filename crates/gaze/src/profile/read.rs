//! The profile engine: a delimited log streamed row by row through a [`Profile`] into the
//! canonical [`Recording`], in the head's frame (the gaze frame when there is no head). Invalid
//! samples are kept, flagged, and counted by reason; a field that is not what the profile says
//! is an error naming the profile line and the log line and column.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use glam::{DQuat, DVec3};

use super::load::Profile;
use super::plan::{DirSrc, Miss, RaySrc, Resolver, RotSrc, Test, VecSrc};
use super::rotation::{check_unit, QuatCheck};
use super::spec::{Combine, GazeSpace, HeadSource, TimeUnit};
use super::table::LogReader;
use crate::formats::{cyclopean, ConvertOptions, Converted, PoseJoin, PoseLog};
use crate::{Frame, GazeError, GazeSample, Ray, Recording, SampleGaze};

/// Reads `path` through `profile`. XDF files (by their magic, or a profile with `[xdf]`) go to
/// the XDF reader with the profile's stream selection.
pub fn read(profile: &Profile, path: &Path, o: &ConvertOptions) -> Result<Converted, GazeError> {
    if profile.spec.xdf.is_some() || crate::formats::source::is_xdf(path) {
        let mut selection = profile.spec.xdf.clone().unwrap_or_default();
        // The [gaze] frame and space apply to the XDF gaze stream unless [xdf] says otherwise.
        selection.frame = selection.frame.or(profile.spec.gaze.frame);
        if selection.space.is_none() {
            selection.space = Some(match profile.spec.gaze.space {
                GazeSpace::Head => crate::formats::xdf::Space::Head,
                GazeSpace::World => crate::formats::xdf::Space::World,
            });
        }
        let o = ConvertOptions {
            xdf: Some(selection),
            ..o.clone()
        };
        return crate::formats::convert(crate::formats::Format::Xdf, path, &o);
    }
    let mut log = LogReader::open(path, &profile.spec.table).map_err(|e| match e {
        // A `[table]` key the reader refused: the profile's fault, at its line.
        GazeError::Csv {
            line: 0, message, ..
        } => GazeError::Profile {
            path: profile.source.clone(),
            line: profile.line_of_section("table"),
            message,
        },
        e => e,
    })?;
    let headers = log.headers.clone();
    let r = Resolver {
        profile,
        log: path,
        headers: &headers,
        header_line: log.header_line,
        decimal_comma: log.layout.decimal_comma,
    };
    let plan = Plan::new(&r, o)?;
    let mut state = State::default();
    while let Some((rec, line)) = log.next_row()? {
        plan.row(&r, rec, line, &mut state)?;
    }
    if let HeadSrc::PoseLog { .. } = plan.head {
        if !state.recording.samples.is_empty() && state.posed == 0 {
            return Err(GazeError::Csv {
                path: path.to_path_buf(),
                line: log.header_line + 1,
                message: format!(
                    "no gaze sample has a --pose sample within {} ms: the pose log must share this log's clock (column `{}`, unit {:?})",
                    plan.tolerance_ms(),
                    headers[plan.time.index],
                    plan.unit
                ),
            });
        }
    }
    if state.recording.samples.is_empty() {
        return Err(GazeError::Csv {
            path: path.to_path_buf(),
            line: log.header_line,
            message: "the log has a header but no rows".into(),
        });
    }
    let mut notes = vec![format!(
        "read with profile {} ({}): delimiter `{}`{}",
        profile.name,
        profile.source,
        super::table::delimiter_name(log.layout.delimiter),
        if log.layout.detected {
            " (detected)"
        } else {
            ""
        }
    )];
    if let Some(b) = &state.backwards {
        notes.push(b.clone());
    }
    Ok(Converted {
        recording: state.recording,
        handedness: Some(plan.out_frame),
        notes,
        invalid_reasons: state.reasons.into_iter().collect(),
        time_backwards: state.backwards,
        head_poses: state.head_poses,
    })
}

/// A time field: integers keep their precision (1e18 ns clocks), others are floats.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
enum Clock {
    Int(i128),
    Float(f64),
}

impl Clock {
    fn f(self) -> f64 {
        match self {
            Clock::Int(i) => i as f64,
            Clock::Float(f) => f,
        }
    }

    fn before(self, other: Clock) -> bool {
        match (self, other) {
            (Clock::Int(a), Clock::Int(b)) => a < b,
            (a, b) => a.f() < b.f(),
        }
    }

    /// Seconds from `origin` at `scale` seconds per unit.
    fn since(self, origin: Clock, scale: f64) -> f64 {
        match (self, origin) {
            // Exact in f64 (below 2^53): the same arithmetic as the format adapters, so their
            // profiles write the same bytes.
            (Clock::Int(a), Clock::Int(b)) if a.abs() < 1 << 53 && b.abs() < 1 << 53 => {
                a as f64 * scale - b as f64 * scale
            }
            // Larger clocks (1e18 ns) subtract exactly first.
            (Clock::Int(a), Clock::Int(b)) => (a - b) as f64 * scale,
            (a, b) => a.f() * scale - b.f() * scale,
        }
    }
}

/// A sample of a row: why it is invalid, its gaze, and the head pose of a world-space ray.
type Emitted = (Option<String>, SampleGaze, Option<(DVec3, DQuat)>);

/// A row's head pose (position, rotation), or why it has none.
type HeadPose = Result<(DVec3, DQuat), String>;

/// Where the head pose comes from.
enum HeadSrc {
    None,
    Columns {
        position: Option<VecSrc>,
        rotation: RotSrc,
        scale: f64,
        valid: Vec<Test>,
    },
    PoseLog {
        log: PoseLog,
        join: PoseJoin,
        tolerance_s: f64,
    },
}

/// The gaze rays of a row.
enum Eyes {
    One(RaySrc),
    Two {
        left: Option<RaySrc>,
        right: Option<RaySrc>,
        combine: Combine,
        one_eye: bool,
    },
}

/// Subject and stimulus names: a column or one value.
enum Name {
    Column(super::plan::Field),
    Value(String),
}

/// A profile resolved against this log.
struct Plan {
    time: super::plan::Field,
    unit: TimeUnit,
    format: Option<String>,
    scale: f64,
    subject: Name,
    stimulus: Option<Name>,
    head: HeadSrc,
    eyes: Eyes,
    common: Vec<Test>,
    space: GazeSpace,
    gaze_scale: f64,
    gaze_frame: Frame,
    out_frame: Frame,
}

/// What the row loop accumulates.
#[derive(Default)]
struct State {
    recording: Recording,
    subjects: Vec<Subject>,
    subject_ids: HashMap<String, usize>,
    /// The last row's subject name and index.
    last: Option<(String, usize)>,
    stimuli: HashMap<String, u32>,
    reasons: BTreeMap<String, u64>,
    backwards: Option<String>,
    head_poses: Vec<(DVec3, DQuat)>,
    /// Rows that found a head pose in the pose log.
    posed: u64,
}

struct Subject {
    id: u32,
    next: u32,
    first: Clock,
    previous: (Clock, u64),
}

impl Plan {
    fn new(r: &Resolver, o: &ConvertOptions) -> Result<Plan, GazeError> {
        let s = &r.profile.spec;
        let p = r.profile;
        let t = s
            .time
            .as_ref()
            .ok_or_else(|| p.error("time", "time", "a delimited log needs [time]"))?;
        let name =
            |n: &Option<super::spec::NameSource>, key: &str| -> Result<Option<Name>, GazeError> {
                Ok(match n {
                    Some(n) => match (&n.column, &n.value) {
                        (Some(c), _) => Some(Name::Column(r.column(c, key)?)),
                        (None, Some(v)) => Some(Name::Value(v.clone())),
                        (None, None) => None,
                    },
                    None => None,
                })
            };
        let subject = match (&o.subject, name(&s.subject, "subject")?) {
            (Some(v), _) => Name::Value(v.clone()),
            (None, Some(n)) => n,
            (None, None) => Name::Value(
                r.log
                    .file_stem()
                    .map_or_else(|| "S01".into(), |f| f.to_string_lossy().into_owned()),
            ),
        };
        let head = match &s.head {
            None => HeadSrc::None,
            Some(h) if h.from == HeadSource::PoseLog => {
                let pose = o.pose.as_deref().ok_or_else(|| GazeError::Mismatch {
                    profile: p.source.clone(),
                    profile_line: p.line_of("from"),
                    log: r.log.to_path_buf(),
                    log_line: r.header_line,
                    column: String::new(),
                    message: "the log holds no head pose ([head] from = \"pose-log\"): pass --pose POSE_LOG (columns timestamp, position, rotation on this log's clock)".into(),
                })?;
                HeadSrc::PoseLog {
                    log: PoseLog::load(pose, t.unit.seconds(), h.unit)?,
                    join: match h.join.as_deref() {
                        Some("nearest") => PoseJoin::Nearest,
                        Some(_) => PoseJoin::Interpolate,
                        None => o.pose_join,
                    },
                    tolerance_s: h.tolerance_ms.unwrap_or(o.pose_tolerance_ms) * 1e-3,
                }
            }
            Some(h) => HeadSrc::Columns {
                position: h
                    .position
                    .as_ref()
                    .map(|c| r.vector(c, 3, "position"))
                    .transpose()?,
                rotation: match &h.rotation {
                    Some(rot) => r.rotation(rot)?,
                    None => return Err(p.error("rotation", "head", "[head] needs rotation")),
                },
                scale: h.unit.to_metres(),
                valid: r.tests(h.valid.as_ref())?,
            },
        };
        let g = &s.gaze;
        let eyes = if g.left.is_some() || g.right.is_some() {
            Eyes::Two {
                left: g.left.as_ref().map(|e| r.ray(e)).transpose()?,
                right: g.right.as_ref().map(|e| r.ray(e)).transpose()?,
                combine: g.combine.unwrap_or(Combine::Cyclopean),
                one_eye: g.one_eye.unwrap_or(false),
            }
        } else {
            Eyes::One(r.ray(&g.ray())?)
        };
        let common = match &eyes {
            Eyes::One(_) => Vec::new(),
            Eyes::Two { .. } => r.tests(g.valid.as_ref())?,
        };
        let out_frame = match (&s.head, g.frame) {
            (Some(h), _) => h.frame,
            (None, Some(f)) => f,
            (None, None) => return Err(p.error("frame", "gaze", "[gaze] needs frame")),
        };
        Ok(Plan {
            time: r.column(&t.column, "column")?,
            unit: t.unit,
            format: t.format.clone(),
            scale: t.unit.seconds(),
            subject,
            stimulus: name(&s.stimulus, "stimulus")?,
            head,
            eyes,
            common,
            space: g.space,
            gaze_scale: g.unit.to_metres(),
            gaze_frame: g.frame.unwrap_or(out_frame),
            out_frame,
        })
    }

    // === One row: time, names, head pose, rays, samples
    fn row(
        &self,
        r: &Resolver,
        rec: &csv::ByteRecord,
        line: u64,
        st: &mut State,
    ) -> Result<(), GazeError> {
        let clock = match r.text(rec, self.time) {
            Ok(text) => Some(self.clock(r, text, line)?),
            Err(_) => None,
        };
        let sid = match &self.subject {
            Name::Value(v) => st.subject(v, clock, line),
            Name::Column(f) => {
                // A row too short to name its subject belongs to the previous row's.
                let name = match r.text(rec, *f) {
                    Ok(t) => String::from_utf8_lossy(t).trim().to_string(),
                    Err(_) => st.last.as_ref().map(|(n, _)| n.clone()).unwrap_or_default(),
                };
                st.subject(&name, clock, line)
            }
        };
        let stimulus = self.stimulus(r, rec, line, st)?;
        let mut reason: Option<String> = None;
        let sample = match self.rays(r, rec, line, clock, &mut st.posed) {
            Ok(s) => s,
            Err(Miss::Short) => {
                reason = Some("row shorter than the header".into());
                Vec::new()
            }
            Err(Miss::Bad(e)) => return Err(e),
        };
        let sub = &st.subjects[sid];
        let t = match clock {
            Some(c) => c.since(sub.first, self.scale),
            None => f64::NAN,
        };
        if let Some(c) = clock {
            let (prev, prev_line) = sub.previous;
            if c.before(prev) && st.backwards.is_none() {
                st.backwards = Some(format!(
                    "the time column `{}` runs backwards on line {line} (earlier than line {prev_line})",
                    r.headers[self.time.index]
                ));
            }
            st.subjects[sid].previous = (c, line);
        }
        let id = st.subjects[sid].id;
        let emit: Vec<Emitted> = if sample.is_empty() {
            let nan = SampleGaze::World(Ray {
                origin: DVec3::NAN,
                direction: DVec3::NAN,
            });
            vec![(reason, nan, Some((DVec3::NAN, DQuat::IDENTITY)))]
        } else {
            sample
        };
        let world_heads = self.space == GazeSpace::World && !matches!(self.head, HeadSrc::None);
        for (why, gaze, head) in emit {
            if let Some(w) = &why {
                *st.reasons.entry(w.clone()).or_insert(0) += 1;
            }
            let sub = &mut st.subjects[sid];
            let index = sub.next;
            sub.next += 1;
            st.recording.samples.push(GazeSample {
                subject: id,
                index,
                t,
                valid: why.is_none(),
                gaze,
                model_yaw_deg: None,
                stimulus,
            });
            if world_heads {
                st.head_poses
                    .push(head.unwrap_or((DVec3::NAN, DQuat::IDENTITY)));
            }
        }
        Ok(())
    }

    fn clock(&self, r: &Resolver, text: &[u8], line: u64) -> Result<Clock, GazeError> {
        let s = String::from_utf8_lossy(text);
        let s = s.trim();
        let parsed = if self.unit == TimeUnit::Datetime {
            let fmt = self.format.as_deref().unwrap_or("%Y-%m-%d %H:%M:%S%.f");
            chrono::NaiveDateTime::parse_from_str(s, fmt)
                .ok()
                .and_then(|d| d.and_utc().timestamp_nanos_opt())
                .or_else(|| {
                    chrono::NaiveTime::parse_from_str(s, fmt).ok().map(|t| {
                        use chrono::Timelike;
                        t.num_seconds_from_midnight() as i64 * 1_000_000_000 + t.nanosecond() as i64
                    })
                })
                .map(|ns| Clock::Int(ns as i128))
        } else if let Ok(i) = s.parse::<i128>() {
            Some(Clock::Int(i))
        } else {
            super::table::parse_number(text, r.decimal_comma)
                .filter(|v| v.is_finite())
                .map(Clock::Float)
        };
        parsed.ok_or_else(|| {
            r.mismatch(
                line,
                self.time,
                match self.unit {
                    TimeUnit::Datetime => format!(
                        "`{s}` does not match [time] format {:?}",
                        self.format.as_deref().unwrap_or_default()
                    ),
                    _ => format!("`{s}` is not a finite number"),
                },
            )
        })
    }

    fn stimulus(
        &self,
        r: &Resolver,
        rec: &csv::ByteRecord,
        line: u64,
        st: &mut State,
    ) -> Result<Option<u32>, GazeError> {
        let name = match &self.stimulus {
            None => return Ok(None),
            Some(Name::Value(v)) => v.clone(),
            Some(Name::Column(f)) => match r.text(rec, *f) {
                Ok(t) => String::from_utf8_lossy(t).trim().to_string(),
                Err(_) => return Ok(None),
            },
        };
        if name.is_empty() {
            return Ok(None);
        }
        if let Some(&i) = st.stimuli.get(&name) {
            return Ok(Some(i));
        }
        if let Err(why) = crate::recording::check_stimulus_name(&name) {
            let f = match &self.stimulus {
                Some(Name::Column(f)) => *f,
                _ => self.time,
            };
            return Err(r.mismatch(line, f, why));
        }
        let i = st.recording.stimuli.len() as u32;
        st.recording.stimuli.push(name.clone());
        st.stimuli.insert(name, i);
        Ok(Some(i))
    }

    /// The head pose at this row: position (m) and rotation in the output frame, or why not.
    fn head(
        &self,
        r: &Resolver,
        rec: &csv::ByteRecord,
        line: u64,
        clock: Option<Clock>,
    ) -> Result<Option<HeadPose>, Miss> {
        Ok(match &self.head {
            HeadSrc::None => None,
            HeadSrc::Columns {
                position,
                rotation,
                scale,
                valid,
            } => {
                let p = match position {
                    Some(src) => r.vec3(rec, line, src)? * *scale,
                    None => DVec3::ZERO,
                };
                let q = r.rotate(rec, line, rotation)?;
                Some(match r.failed(rec, line, valid)? {
                    Some(why) => Err(why),
                    None if check_unit(q) == QuatCheck::Zero => Err("zero head rotation".into()),
                    None => Ok((p, q)),
                })
            }
            HeadSrc::PoseLog {
                log,
                join,
                tolerance_s,
            } => {
                let t = clock.map_or(f64::NAN, |c| c.f() * self.scale);
                Some(
                    log.at(t, *join, *tolerance_s)
                        .ok_or_else(|| format!("no --pose sample within {} ms", tolerance_s * 1e3)),
                )
            }
        })
    }

    /// One eye's origin and direction in the gaze frame (metres), and why it is invalid.
    fn eye(
        &self,
        r: &Resolver,
        rec: &csv::ByteRecord,
        line: u64,
        e: &RaySrc,
    ) -> Result<(DVec3, DVec3, Option<String>), Miss> {
        let origin = match &e.origin {
            Some(src) => r.vec3(rec, line, src)? * self.gaze_scale,
            None => DVec3::ZERO,
        };
        let direction = match &e.direction {
            DirSrc::Vector(src) => r.vec3(rec, line, src)?,
            DirSrc::Rotation { quat, forward } => r.quat(rec, line, quat)? * *forward,
            DirSrc::Point(src) => r.vec3(rec, line, src)? * self.gaze_scale - origin,
        };
        Ok((origin, direction, r.failed(rec, line, &e.valid)?))
    }

    /// The samples of a row: one ray, or one per eye with `combine = "both"`.
    fn rays(
        &self,
        r: &Resolver,
        rec: &csv::ByteRecord,
        line: u64,
        clock: Option<Clock>,
        posed: &mut u64,
    ) -> Result<Vec<Emitted>, Miss> {
        let head = self.head(r, rec, line, clock)?;
        let common = r.failed(rec, line, &self.common)?;
        let rays: Vec<(DVec3, DVec3, Option<String>)> = match &self.eyes {
            Eyes::One(e) => vec![self.eye(r, rec, line, e)?],
            Eyes::Two {
                left,
                right,
                combine,
                one_eye,
            } => {
                let l = left
                    .as_ref()
                    .map(|e| self.eye(r, rec, line, e))
                    .transpose()?;
                let rt = right
                    .as_ref()
                    .map(|e| self.eye(r, rec, line, e))
                    .transpose()?;
                match (combine, l, rt) {
                    (Combine::Left, Some(l), _) => vec![l],
                    (Combine::Right, _, Some(rt)) => vec![rt],
                    (Combine::Both, Some(l), Some(rt)) => vec![l, rt],
                    (Combine::Cyclopean, Some(l), Some(rt)) => {
                        let (o, d) = cyclopean((l.0, l.1), (rt.0, rt.1));
                        vec![match (l.2, rt.2) {
                            (None, None) => (o, d, None),
                            (Some(_), None) if *one_eye => (rt.0, rt.1, None),
                            (None, Some(_)) if *one_eye => (l.0, l.1, None),
                            (Some(w), _) | (None, Some(w)) => (o, d, Some(w)),
                        }]
                    }
                    _ => return Err(Miss::Short),
                }
            }
        };
        let (head_pose, head_why) = match head {
            None => (None, None),
            Some(Ok(p)) => (Some(p), None),
            Some(Err(why)) => (None, Some(why)),
        };
        if head_pose.is_some() {
            *posed += 1;
        }
        let f = |v: DVec3| self.out_frame.from_frame(self.gaze_frame, v);
        Ok(rays
            .into_iter()
            .map(|(origin, direction, why)| {
                let why = common.clone().or(head_why.clone()).or(why);
                let (hp, hq) = head_pose.unwrap_or((DVec3::NAN, DQuat::IDENTITY));
                match (self.space, &self.head) {
                    (GazeSpace::Head, _) => (
                        why,
                        SampleGaze::Head {
                            head_position: hp,
                            head_rotation: hq,
                            eye_offset: f(origin),
                            gaze: f(direction),
                        },
                        None,
                    ),
                    (GazeSpace::World, head) => {
                        let origin = match self.has_origin() {
                            true => f(origin),
                            false => hp,
                        };
                        let pose = match head {
                            HeadSrc::None => None,
                            _ => Some((hp, hq)),
                        };
                        (
                            why,
                            SampleGaze::World(Ray {
                                origin,
                                direction: f(direction),
                            }),
                            pose,
                        )
                    }
                }
            })
            .collect())
    }

    fn tolerance_ms(&self) -> f64 {
        match &self.head {
            HeadSrc::PoseLog { tolerance_s, .. } => tolerance_s * 1e3,
            _ => 0.0,
        }
    }

    fn has_origin(&self) -> bool {
        match &self.eyes {
            Eyes::One(e) => e.origin.is_some(),
            Eyes::Two { .. } => true,
        }
    }
}

impl State {
    /// The index of the subject named `name`, created on its first row (the last row's subject
    /// is found without a lookup).
    fn subject(&mut self, name: &str, clock: Option<Clock>, line: u64) -> usize {
        let i = match &self.last {
            Some((last, i)) if last == name => *i,
            _ => {
                let i = match self.subject_ids.get(name) {
                    Some(&i) => i,
                    None => {
                        let id = self.recording.subjects.len() as u32;
                        self.recording.subjects.push(name.to_string());
                        let c = clock.unwrap_or(Clock::Float(f64::NAN));
                        self.subjects.push(Subject {
                            id,
                            next: 0,
                            first: c,
                            previous: (c, line),
                        });
                        self.subject_ids
                            .insert(name.to_string(), self.subjects.len() - 1);
                        self.subjects.len() - 1
                    }
                };
                self.last = Some((name.to_string(), i));
                i
            }
        };
        // A subject whose first rows had no time starts at its first time.
        if let (Some(c), s) = (clock, &mut self.subjects[i]) {
            if matches!(s.first, Clock::Float(f) if f.is_nan()) {
                s.first = c;
                s.previous = (c, line);
            }
        }
        i
    }
}

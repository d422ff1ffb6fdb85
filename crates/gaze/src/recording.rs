//! The canonical gaze recording: a CSV file with a header, one row per eye tracker sample.
//! See docs/formats.md for the columns.

use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use glam::{DQuat, DVec3};
use serde::Serialize;

use crate::{GazeError, Ray, Scene};

/// Columns of the head-pose form, in order.
pub const HEAD_COLUMNS: [&str; 13] = [
    "head_x", "head_y", "head_z", "head_qx", "head_qy", "head_qz", "head_qw", "eye_x", "eye_y",
    "eye_z", "gaze_x", "gaze_y", "gaze_z",
];
/// Columns of the world-ray form, in order.
pub const WORLD_COLUMNS: [&str; 6] = [
    "origin_x", "origin_y", "origin_z", "dir_x", "dir_y", "dir_z",
];

/// The gaze of one sample, in the log's units and handedness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SampleGaze {
    /// Head pose in the world plus eye offset and gaze direction in the head frame.
    Head {
        head_position: DVec3,
        head_rotation: DQuat,
        eye_offset: DVec3,
        gaze: DVec3,
    },
    /// A ready world ray.
    World(Ray),
}

impl SampleGaze {
    /// The world gaze ray: origin = head + R * eye, direction = R * gaze (normalized). `None` for
    /// non-finite values or a zero direction or rotation.
    pub fn world_ray(&self) -> Option<Ray> {
        let (origin, direction) = match *self {
            SampleGaze::Head {
                head_position,
                head_rotation,
                eye_offset,
                gaze,
            } => {
                let n = head_rotation.length();
                if !(n.is_finite() && n > 1e-9) {
                    return None;
                }
                let r = head_rotation / n;
                (head_position + r * eye_offset, r * gaze)
            }
            SampleGaze::World(ray) => (ray.origin, ray.direction),
        };
        let len = direction.length();
        (origin.is_finite() && len.is_finite() && len > 1e-12).then(|| Ray {
            origin,
            direction: direction / len,
        })
    }
}

/// One eye tracker sample.
#[derive(Debug, Clone, PartialEq)]
pub struct GazeSample {
    /// Index into [`Recording::subjects`].
    pub subject: u32,
    /// Position of the sample among its subject's rows, from 0 (odd/even split of Eq. 12).
    pub index: u32,
    /// Time in seconds from the start of the subject's trial.
    pub t: f64,
    /// The tracker's own validity flag (`valid` column; true when absent).
    pub valid: bool,
    pub gaze: SampleGaze,
    /// The model's yaw at this sample if the log recorded it (`model_yaw_deg`).
    pub model_yaw_deg: Option<f64>,
    /// Index into [`Recording::stimuli`]: the stimulus shown at this sample (`stimulus`
    /// column, or an XDF marker stream); `None` when the log names none.
    pub stimulus: Option<u32>,
}

impl GazeSample {
    /// The world ray of a usable sample: flagged valid, finite, non-zero direction.
    pub fn usable_ray(&self) -> Option<Ray> {
        if self.valid && self.t.is_finite() {
            self.gaze.world_ray()
        } else {
            None
        }
    }
}

/// A usable sample's gaze ray in the mesh file's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshRay {
    pub subject: u32,
    /// The sample's index among its subject's rows (odd/even split of Eq. 12).
    pub index: u32,
    pub ray: Ray,
}

/// Why samples were skipped. Skipping is never fatal.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct SkipCounts {
    /// `valid` = 0/false.
    pub flagged_invalid: u64,
    /// NaN, inf or empty values in a needed field.
    pub non_finite: u64,
    /// Zero-length gaze direction or head quaternion.
    pub zero_direction: u64,
}

impl SkipCounts {
    pub fn total(&self) -> u64 {
        self.flagged_invalid + self.non_finite + self.zero_direction
    }
}

/// A whole recording: all subjects' samples in file order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Recording {
    pub subjects: Vec<String>,
    pub samples: Vec<GazeSample>,
    /// Names of the stimuli shown, in order of first appearance (empty for one-stimulus logs).
    pub stimuli: Vec<String>,
}

/// Checks a stimulus name, which becomes an output folder name: not empty, no path separator,
/// no `..`, no control character. Returns why not.
pub fn check_stimulus_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("a stimulus name must not be empty".into());
    }
    if name.contains(['/', '\\']) || name.contains("..") || name == "." {
        return Err(format!(
            "stimulus name {name:?} would not be a plain folder name: no `/`, `\\` or `..`"
        ));
    }
    if name.chars().any(char::is_control) {
        return Err(format!("stimulus name {name:?} holds a control character"));
    }
    Ok(())
}

fn parse_f64(field: &str) -> Option<f64> {
    let f = field.trim();
    if f.is_empty() {
        return Some(f64::NAN);
    }
    f.parse::<f64>().ok()
}

fn parse_bool(field: &str) -> Option<bool> {
    match field.trim().to_ascii_lowercase().as_str() {
        "1" | "true" | "valid" | "yes" => Some(true),
        "0" | "false" | "invalid" | "no" => Some(false),
        _ => None,
    }
}

impl Recording {
    /// Reads a canonical CSV recording. Malformed rows are errors naming file, line and column;
    /// invalid samples (flag, NaN, zero direction) are kept, counted by [`Recording::skip_counts`].
    pub fn load(path: &Path) -> Result<Recording, GazeError> {
        let file = std::fs::File::open(path).map_err(|source| GazeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::read(std::io::BufReader::new(file), path)
    }

    /// Reads from any reader; `path` only names the source in errors.
    pub fn read<R: std::io::Read>(reader: R, path: &Path) -> Result<Recording, GazeError> {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(reader);
        let csv_err = |e: csv::Error| GazeError::Csv {
            path: path.to_path_buf(),
            line: e.position().map_or(0, |p| p.line()),
            message: e.to_string(),
        };
        let headers = rdr.headers().map_err(csv_err)?.clone();
        let col = |name: &str| headers.iter().position(|h| h == name);
        let required = |names: &[&str]| -> Result<Vec<usize>, Vec<String>> {
            let found: Vec<Option<usize>> = names.iter().map(|n| col(n)).collect();
            if found.iter().all(Option::is_some) {
                Ok(found.into_iter().flatten().collect())
            } else {
                Err(names
                    .iter()
                    .zip(&found)
                    .filter(|(_, f)| f.is_none())
                    .map(|(n, _)| n.to_string())
                    .collect())
            }
        };
        // The eye offset is optional: neither needed nor named as missing.
        let head_needed: Vec<&str> = HEAD_COLUMNS
            .iter()
            .copied()
            .filter(|c| !c.starts_with("eye_"))
            .collect();
        let missing = |m: Vec<String>| GazeError::MissingColumns {
            path: path.to_path_buf(),
            missing: m.join(", "),
            head: head_needed.join(","),
            world: WORLD_COLUMNS.join(","),
        };
        let base = required(&["subject", "t"]).map_err(missing)?;
        enum Form {
            Head(Vec<usize>, Option<[usize; 3]>),
            World(Vec<usize>),
        }
        let form = match (required(&head_needed), required(&WORLD_COLUMNS)) {
            (Ok(h), _) => {
                let eye = required(&["eye_x", "eye_y", "eye_z"])
                    .ok()
                    .map(|e| [e[0], e[1], e[2]]);
                Form::Head(h, eye)
            }
            (Err(_), Ok(w)) => Form::World(w),
            (Err(h), Err(_)) => return Err(missing(h)),
        };
        let valid_col = col("valid");
        let yaw_col = col("model_yaw_deg");
        let stimulus_col = col("stimulus");

        let mut rec = Recording::default();
        let mut subject_index: HashMap<String, u32> = HashMap::new();
        let mut stimulus_index: HashMap<String, u32> = HashMap::new();
        let mut counts: Vec<u32> = Vec::new();
        let mut record = csv::StringRecord::new();
        while rdr.read_record(&mut record).map_err(csv_err)? {
            let line = record.position().map_or(0, |p| p.line());
            let field = |i: usize| record.get(i).unwrap_or("");
            let num = |i: usize| -> Result<f64, GazeError> {
                parse_f64(field(i)).ok_or_else(|| GazeError::Field {
                    path: path.to_path_buf(),
                    line,
                    column: headers.get(i).unwrap_or("?").to_string(),
                    value: field(i).to_string(),
                    expected: "a number",
                })
            };
            let subject_name = field(base[0]).to_string();
            let next = subject_index.len() as u32;
            let subject = *subject_index
                .entry(subject_name.clone())
                .or_insert_with(|| {
                    rec.subjects.push(subject_name);
                    counts.push(0);
                    next
                });
            let t = num(base[1])?;
            let v3 = |idx: &[usize]| -> Result<DVec3, GazeError> {
                Ok(DVec3::new(num(idx[0])?, num(idx[1])?, num(idx[2])?))
            };
            let gaze = match &form {
                Form::Head(h, eye) => SampleGaze::Head {
                    head_position: v3(&h[0..3])?,
                    head_rotation: DQuat::from_xyzw(num(h[3])?, num(h[4])?, num(h[5])?, num(h[6])?),
                    eye_offset: match eye {
                        Some(e) => v3(e)?,
                        None => DVec3::ZERO,
                    },
                    gaze: v3(&h[7..10])?,
                },
                Form::World(w) => SampleGaze::World(Ray {
                    origin: v3(&w[0..3])?,
                    direction: v3(&w[3..6])?,
                }),
            };
            let valid = match valid_col {
                Some(i) if !field(i).is_empty() => {
                    parse_bool(field(i)).ok_or_else(|| GazeError::Field {
                        path: path.to_path_buf(),
                        line,
                        column: "valid".into(),
                        value: field(i).to_string(),
                        expected: "0/1/true/false",
                    })?
                }
                _ => true,
            };
            let model_yaw_deg = match yaw_col {
                Some(i) => Some(num(i)?).filter(|y| y.is_finite()),
                None => None,
            };
            let stimulus = match stimulus_col.map(field) {
                Some(name) if !name.is_empty() => {
                    check_stimulus_name(name).map_err(|message| GazeError::Csv {
                        path: path.to_path_buf(),
                        line,
                        message: format!("column `stimulus`: {message}"),
                    })?;
                    Some(rec.stimulus_id(&mut stimulus_index, name))
                }
                _ => None,
            };
            let index = counts[subject as usize];
            counts[subject as usize] += 1;
            rec.samples.push(GazeSample {
                subject,
                index,
                t,
                valid,
                gaze,
                model_yaw_deg,
                stimulus,
            });
        }
        Ok(rec)
    }

    /// The index of stimulus `name` in [`Recording::stimuli`], appended when new (`lookup`
    /// caches the indices).
    pub(crate) fn stimulus_id(&mut self, lookup: &mut HashMap<String, u32>, name: &str) -> u32 {
        if let Some(&i) = lookup.get(name) {
            return i;
        }
        let i = self.stimuli.len() as u32;
        self.stimuli.push(name.to_string());
        lookup.insert(name.to_string(), i);
        i
    }

    /// The name of a sample's stimulus, if it has one.
    pub fn stimulus_of(&self, sample: &GazeSample) -> Option<&str> {
        sample
            .stimulus
            .and_then(|i| self.stimuli.get(i as usize))
            .map(String::as_str)
    }

    /// How many samples show each stimulus of [`Recording::stimuli`], and how many none.
    pub fn stimulus_counts(&self) -> (Vec<usize>, usize) {
        let mut counts = vec![0; self.stimuli.len()];
        let mut none = 0;
        for s in &self.samples {
            match s.stimulus.and_then(|i| counts.get_mut(i as usize)) {
                Some(c) => *c += 1,
                None => none += 1,
            }
        }
        (counts, none)
    }

    /// The part of the recording that shows stimulus `name`, as if read from a file holding
    /// only its rows: subjects in order of first appearance, samples renumbered per subject
    /// from 0 (so the odd/even split and the seeds match a recording of that stimulus alone).
    pub fn select_stimulus(&self, name: &str) -> Recording {
        let wanted = self.stimuli.iter().position(|s| s == name);
        let mut out = Recording {
            subjects: Vec::new(),
            samples: Vec::new(),
            stimuli: vec![name.to_string()],
        };
        let Some(wanted) = wanted else {
            return out;
        };
        let mut remap: Vec<Option<u32>> = vec![None; self.subjects.len()];
        let mut counts: Vec<u32> = Vec::new();
        for s in &self.samples {
            if s.stimulus != Some(wanted as u32) {
                continue;
            }
            let Some(slot) = remap.get_mut(s.subject as usize) else {
                continue;
            };
            let subject = *slot.get_or_insert_with(|| {
                out.subjects.push(self.subjects[s.subject as usize].clone());
                counts.push(0);
                (out.subjects.len() - 1) as u32
            });
            let index = counts[subject as usize];
            counts[subject as usize] += 1;
            out.samples.push(GazeSample {
                subject,
                index,
                stimulus: Some(0),
                ..s.clone()
            });
        }
        out
    }

    /// Appends `other`'s samples as if its rows followed this recording's in one file:
    /// subjects and stimuli are matched by name (new ones appended in order of appearance) and
    /// each sample's index continues its subject's count.
    pub fn append(&mut self, other: Recording) {
        fn index_of(names: &mut Vec<String>, name: &str) -> u32 {
            let at = names.iter().position(|n| n == name).unwrap_or_else(|| {
                names.push(name.to_string());
                names.len() - 1
            });
            at as u32
        }
        let mut counts = vec![0u32; self.subjects.len()];
        for s in &self.samples {
            counts[s.subject as usize] += 1;
        }
        let subjects: Vec<u32> = other
            .subjects
            .iter()
            .map(|n| index_of(&mut self.subjects, n))
            .collect();
        let stimuli: Vec<u32> = other
            .stimuli
            .iter()
            .map(|n| index_of(&mut self.stimuli, n))
            .collect();
        counts.resize(self.subjects.len(), 0);
        for mut s in other.samples {
            s.subject = subjects[s.subject as usize];
            s.index = counts[s.subject as usize];
            counts[s.subject as usize] += 1;
            s.stimulus = s.stimulus.map(|k| stimuli[k as usize]);
            self.samples.push(s);
        }
    }
    /// Counts the samples that will be skipped, by reason.
    pub fn skip_counts(&self) -> SkipCounts {
        let mut c = SkipCounts::default();
        for s in &self.samples {
            if !s.valid {
                c.flagged_invalid += 1;
            } else if s.usable_ray().is_none() {
                let finite = s.t.is_finite()
                    && match s.gaze {
                        SampleGaze::Head {
                            head_position,
                            head_rotation,
                            eye_offset,
                            gaze,
                        } => {
                            head_position.is_finite()
                                && head_rotation.is_finite()
                                && eye_offset.is_finite()
                                && gaze.is_finite()
                        }
                        SampleGaze::World(r) => r.origin.is_finite() && r.direction.is_finite(),
                    };
                if finite {
                    c.zero_direction += 1;
                } else {
                    c.non_finite += 1;
                }
            }
        }
        c
    }

    /// Every usable sample's gaze ray in the mesh file's frame, with the mesh pose at the
    /// sample's time from `scene` (turntable yaw, or the recorded `model_yaw_deg`).
    /// `mesh_diagonal` is the mesh file's AABB diagonal (for `mesh_size`). Unusable samples are
    /// left out; [`Recording::skip_counts`] says why.
    pub fn mesh_rays(&self, scene: &Scene, mesh_diagonal: f64) -> Vec<MeshRay> {
        self.samples
            .iter()
            .filter_map(|s| {
                let log_ray = s.usable_ray()?;
                let name = self
                    .subjects
                    .get(s.subject as usize)
                    .map_or("", String::as_str);
                let pose = scene.pose(scene.yaw_deg(name, s.t, s.model_yaw_deg), mesh_diagonal);
                let ray = scene.ray_in_mesh_frame(log_ray, &pose);
                (ray.origin.is_finite() && ray.direction.is_finite()).then_some(MeshRay {
                    subject: s.subject,
                    index: s.index,
                    ray,
                })
            })
            .collect()
    }

    /// Writes the recording as canonical CSV, in head-pose form if the first sample has a head
    /// pose, else in world-ray form, with `valid`, and `model_yaw_deg` and `stimulus` when any
    /// sample has them.
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        let head = matches!(
            self.samples.first().map(|s| s.gaze),
            Some(SampleGaze::Head { .. })
        );
        let yaw = self.samples.iter().any(|s| s.model_yaw_deg.is_some());
        let stimulus = self.samples.iter().any(|s| s.stimulus.is_some());
        let cols: Vec<&str> = if head {
            HEAD_COLUMNS.to_vec()
        } else {
            WORLD_COLUMNS.to_vec()
        };
        write!(w, "subject,t,{},valid", cols.join(","))?;
        if yaw {
            write!(w, ",model_yaw_deg")?;
        }
        if stimulus {
            write!(w, ",stimulus")?;
        }
        writeln!(w)?;
        // Rows are formatted in parallel, a block at a time, and written in order.
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        const BLOCK: usize = 16_384;
        for batch in self.samples.chunks(BLOCK * threads) {
            let texts: Vec<std::io::Result<Vec<u8>>> = std::thread::scope(|scope| {
                let jobs: Vec<_> = batch
                    .chunks(BLOCK)
                    .map(|rows| {
                        scope.spawn(move || {
                            let mut text = Vec::with_capacity(rows.len() * 128);
                            for s in rows {
                                self.write_row(&mut text, s, head, yaw, stimulus)?;
                            }
                            Ok(text)
                        })
                    })
                    .collect();
                jobs.into_iter()
                    .map(|j| {
                        j.join()
                            .unwrap_or_else(|_| Err(std::io::Error::other("a row writer panicked")))
                    })
                    .collect()
            });
            for text in texts {
                w.write_all(&text?)?;
            }
        }
        Ok(())
    }

    /// One canonical CSV row of sample `s`.
    fn write_row(
        &self,
        w: &mut Vec<u8>,
        s: &GazeSample,
        head: bool,
        yaw: bool,
        stimulus: bool,
    ) -> std::io::Result<()> {
        let name = self
            .subjects
            .get(s.subject as usize)
            .map_or("", String::as_str);
        write!(w, "{},{:.6}", name, s.t)?;
        let values: Vec<f64> = match s.gaze {
            SampleGaze::Head {
                head_position: p,
                head_rotation: q,
                eye_offset: e,
                gaze: g,
            } if head => vec![
                p.x, p.y, p.z, q.x, q.y, q.z, q.w, e.x, e.y, e.z, g.x, g.y, g.z,
            ],
            other => {
                let r = other.world_ray().unwrap_or(Ray {
                    origin: DVec3::NAN,
                    direction: DVec3::NAN,
                });
                if head {
                    vec![f64::NAN; 13]
                } else {
                    let (o, d) = (r.origin, r.direction);
                    vec![o.x, o.y, o.z, d.x, d.y, d.z]
                }
            }
        };
        for v in values {
            if v.is_finite() {
                write!(w, ",{v:.7}")?;
            } else {
                write!(w, ",NaN")?;
            }
        }
        write!(w, ",{}", s.valid as u8)?;
        if yaw {
            match s.model_yaw_deg {
                Some(y) => write!(w, ",{y:.6}")?,
                None => write!(w, ",")?,
            }
        }
        if stimulus {
            write!(w, ",{}", self.stimulus_of(s).unwrap_or(""))?;
        }
        writeln!(w)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> Result<Recording, GazeError> {
        Recording::read(text.as_bytes(), Path::new("rec.csv"))
    }

    #[test]
    fn appending_equals_reading_the_concatenated_rows() {
        let header = "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z,stimulus\n";
        let a = "A,0,0,0,0,0,0,-1,cow\nB,0,0,0,0,0,0,-1,cow\nA,0.1,0,0,0,0,0,-1,cow\n";
        let b = "C,0,0,0,0,0,1,-1,bunny\nA,0.2,0,0,0,1,0,-1,cow\nC,0.1,0,0,0,0,0,-1,cow\n";
        let mut joined = read(&format!("{header}{a}")).unwrap();
        joined.append(read(&format!("{header}{b}")).unwrap());
        let whole = read(&format!("{header}{a}{b}")).unwrap();
        assert_eq!(joined, whole);
        assert_eq!(joined.subjects, vec!["A", "B", "C"]);
        assert_eq!(joined.stimuli, vec!["cow", "bunny"]);
        assert_eq!(
            joined.samples.iter().map(|s| s.index).collect::<Vec<_>>(),
            vec![0, 0, 1, 0, 2, 1]
        );
    }

    #[test]
    fn head_form_with_skips_and_numbering() {
        let text = "subject,t,head_x,head_y,head_z,head_qx,head_qy,head_qz,head_qw,gaze_x,gaze_y,gaze_z,valid\n\
            A,0,0,1.6,2,0,0,0,1,0,0,-1,1\n\
            B,0,0,1.6,2,0,0,0,1,0,0,-1,true\n\
            A,0.011,0,1.6,2,0,0,0,1,NaN,0,-1,1\n\
            A,0.022,0,1.6,2,0,0,0,1,0,0,0,1\n\
            A,0.033,0,1.6,2,0,0,0,1,0,0,-1,0\n";
        let r = read(text).unwrap();
        assert_eq!(r.subjects, vec!["A", "B"]);
        assert_eq!(
            r.samples.iter().map(|s| s.index).collect::<Vec<_>>(),
            vec![0, 0, 1, 2, 3]
        );
        let c = r.skip_counts();
        assert_eq!(
            (c.flagged_invalid, c.non_finite, c.zero_direction),
            (1, 1, 1)
        );
        let ray = r.samples[0].usable_ray().unwrap();
        assert_eq!(ray.origin, DVec3::new(0.0, 1.6, 2.0));
        assert_eq!(ray.direction, DVec3::new(0.0, 0.0, -1.0));
    }

    #[test]
    fn head_rotation_and_eye_offset_apply() {
        // Head turned 90 deg about +y: local -z looks along world -x; eye offset (0.03, 0, 0)
        // in the head frame lands at world z = -0.03.
        let q = DQuat::from_rotation_y(std::f64::consts::FRAC_PI_2);
        let text = format!(
            "subject,t,head_x,head_y,head_z,head_qx,head_qy,head_qz,head_qw,eye_x,eye_y,eye_z,gaze_x,gaze_y,gaze_z\nA,0,1,2,3,{},{},{},{},0.03,0,0,0,0,-2\n",
            q.x, q.y, q.z, q.w
        );
        let ray = read(&text).unwrap().samples[0].usable_ray().unwrap();
        assert!((ray.origin - DVec3::new(1.0, 2.0, 2.97)).length() < 1e-9);
        assert!((ray.direction - DVec3::new(-1.0, 0.0, 0.0)).length() < 1e-9);
    }

    #[test]
    fn errors_name_line_and_column() {
        let e = read("subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z\nA,0,0,0,0,0,0,1\nA,0.1,0,zero,0,0,0,1\n")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 3") && e.contains("origin_y") && e.contains("zero"),
            "{e}"
        );
        let e = read("subject,t,origin_x,origin_y\nA,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("missing column") && e.contains("head_qw"), "{e}");
        assert!(
            !e.contains("eye_") && !e.contains("valid"),
            "optional columns: {e}"
        );
        let e = read("subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z\nA,0,0,0\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2"), "{e}");
        let e = read(
            "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z,valid\nA,0,0,0,0,0,0,1,maybe\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("valid") && e.contains("maybe"), "{e}");
    }

    #[test]
    fn write_then_read_round_trips() {
        let text = "subject,t,head_x,head_y,head_z,head_qx,head_qy,head_qz,head_qw,eye_x,eye_y,eye_z,gaze_x,gaze_y,gaze_z,valid,model_yaw_deg\n\
            A,0.000000,0.1,1.6,2,0,0.1,0,0.99,0.03,0,0,0.1,0,-1,1,12.5\n\
            B,0.011000,0.1,1.6,2,0,0,0,1,0,0,0,NaN,NaN,NaN,0,\n";
        let r = read(text).unwrap();
        let mut out = Vec::new();
        r.write_csv(&mut out).unwrap();
        let back = read(std::str::from_utf8(&out).unwrap()).unwrap();
        assert_eq!(back.subjects, r.subjects);
        assert_eq!(back.samples[0], r.samples[0]);
        assert!(!back.samples[1].valid);
        assert_eq!(back.samples[1].model_yaw_deg, None);
    }

    #[test]
    fn stimulus_column_reads_selects_and_writes() {
        let text = "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z,stimulus\n\
            A,0,0,0,0,0,0,-1,bunny\n\
            B,0,0,0,0,0,0,-1,\n\
            B,0.1,0,0,0,0,0,-1,cube\n\
            A,0.1,0,0,0,0,0,-1,cube\n\
            B,0.2,0,0,0,0,0,-1,cube\n";
        let r = read(text).unwrap();
        assert_eq!(r.stimuli, vec!["bunny", "cube"]);
        assert_eq!(r.stimulus_counts(), (vec![1, 3], 1));
        let cube = r.select_stimulus("cube");
        // As if read from the cube rows alone: B first, renumbered from 0 per subject.
        assert_eq!(cube.subjects, vec!["B", "A"]);
        let at: Vec<(u32, u32)> = cube.samples.iter().map(|s| (s.subject, s.index)).collect();
        assert_eq!(at, vec![(0, 0), (1, 0), (0, 1)]);
        let alone: String = text
            .lines()
            .filter(|l| l.starts_with("subject") || l.ends_with(",cube"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_eq!(cube, read(&alone).unwrap());
        assert!(r.select_stimulus("dragon").samples.is_empty());
        let mut out = Vec::new();
        r.write_csv(&mut out).unwrap();
        let back = read(std::str::from_utf8(&out).unwrap()).unwrap();
        assert_eq!(back.stimuli, r.stimuli);
        let names = |r: &Recording| -> Vec<Option<String>> {
            r.samples
                .iter()
                .map(|s| r.stimulus_of(s).map(str::to_string))
                .collect()
        };
        assert_eq!(names(&back), names(&r));
        for bad in ["../x", "a/b", "a\\b", ".."] {
            let e = read(&format!(
                "subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z,stimulus\nA,0,0,0,0,0,0,-1,{bad}\n"
            ))
            .unwrap_err()
            .to_string();
            assert!(e.contains("line 2") && e.contains("stimulus"), "{e}");
        }
    }
}

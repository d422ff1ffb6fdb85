//! `meshgaze inspect`: reads a delimited log it has never seen, reports its time columns, vector
//! columns and validity flags, and drafts a log profile whose guesses are marked `# CHECK:`.
//! Frames are never guessed: the draft holds a placeholder that does not parse until filled in.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use super::spec::{TableSpec, TimeUnit};
use super::table::{delimiter_name, parse_number, parse_packed, LogReader};
use crate::{GazeError, Units};

/// Rows sampled for the statistics; the rest are only counted.
pub const SAMPLE_ROWS: usize = 20_000;
/// The value written for every frame until the user fills it in (a string no frame accepts).
pub const FRAME_PLACEHOLDER: &str = "\"FILL IN\"";
const FRAME_CHECK: &str = "# CHECK: one of \"unity\", \"openxr\", \"unreal\", \"sranipal\" or { handedness = \"left\"|\"right\", up = \"+y\", forward = \"+z\" }";
/// Text values kept per column (datetime steps, packed vectors).
const TEXT_SAMPLES: usize = 2_000;

/// What `inspect` found in a log.
#[derive(Debug, Clone)]
pub struct Inspection {
    pub path: PathBuf,
    pub delimiter: u8,
    pub detected: bool,
    pub decimal_comma: bool,
    pub comment: Option<u8>,
    pub header_line: u64,
    pub columns: Vec<String>,
    /// All data rows; statistics use the first `sampled`.
    pub rows: u64,
    pub sampled: usize,
    /// Plausible clocks, best first.
    pub times: Vec<TimeColumn>,
    pub vectors: Vec<Vector>,
    pub validity: Vec<Validity>,
    /// Indices into `vectors`: the head position and rotation.
    pub head_position: Option<usize>,
    pub head_rotation: Option<usize>,
    /// Share of consecutive rows whose head pose columns repeat exactly.
    pub repeated_head: Option<f64>,
    pub gaze: GazePlan,
}

/// A time column and the unit that makes its median step an eye-tracker rate.
#[derive(Debug, Clone)]
pub struct TimeColumn {
    pub column: String,
    pub unit: TimeUnit,
    /// For `datetime`: the chrono format that parsed every sampled value.
    pub format: Option<String>,
    pub step_s: f64,
    pub rate_hz: f64,
    pub why: String,
}

/// Three or four columns (or one packed column) read as one vector per row.
#[derive(Debug, Clone)]
pub struct Vector {
    /// Display stem (`gaze_direct_L`).
    pub stem: String,
    /// x, y, z[, w] columns, or the single packed column.
    pub columns: Vec<String>,
    pub packed: bool,
    pub kind: VectorKind,
    pub median_norm: f64,
    pub side: Option<Side>,
    pub why: String,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum VectorKind {
    Direction,
    Quaternion,
    /// x, y, z of a unit quaternion whose w was dropped (norms below 1).
    QuaternionNoW,
    Euler {
        degrees: bool,
    },
    Position(Units),
    Zero,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    Left,
    Right,
}

/// A column that looks like a validity flag, with its values and counts (most frequent first).
#[derive(Debug, Clone)]
pub struct Validity {
    pub column: String,
    pub kind: ValidityKind,
    pub counts: Vec<(String, usize)>,
    pub side: Option<Side>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValidityKind {
    Codes,
    Words,
    Confidence,
}

/// One ray of the draft: indices into `vectors` and `validity`.
#[derive(Debug, Clone, Default)]
pub struct RayPlan {
    pub origin: Option<usize>,
    pub direction: Option<usize>,
    pub point: Option<usize>,
    pub valid: Vec<usize>,
}

/// How the draft reads the gaze.
#[derive(Debug, Clone, Default)]
pub struct GazePlan {
    pub world: bool,
    pub unit: Units,
    pub combined: Option<RayPlan>,
    pub eyes: Option<(RayPlan, RayPlan)>,
}

/// One sampled column: numbers (NaN for empty or text) and a few text values.
struct Col {
    name: String,
    values: Vec<f64>,
    text_rows: usize,
    texts: Vec<String>,
    distinct_text: BTreeMap<String, usize>,
}

/// Inspects the log at `path`.
pub fn inspect(path: &Path) -> Result<Inspection, GazeError> {
    let file = std::fs::File::open(path).map_err(|source| GazeError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    inspect_reader(Box::new(file), path)
}

/// Inspects a log read from `reader`; `path` names it in messages and the draft.
pub fn inspect_reader(reader: Box<dyn Read + Send>, path: &Path) -> Result<Inspection, GazeError> {
    let mut buf = BufReader::new(reader);
    // A log opening with `#` lines has comment lines above its header.
    let hash = buf
        .fill_buf()
        .map(|b| b.first() == Some(&b'#'))
        .map_err(|source| GazeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
    let spec = TableSpec {
        comment: hash.then(|| "#".to_string()),
        ..TableSpec::default()
    };
    let mut log = LogReader::from_reader(Box::new(buf), path, &spec)?;
    let (cols, rows, comma) = sample(&mut log)?;
    if rows == 0 {
        return Err(GazeError::Csv {
            path: path.to_path_buf(),
            line: log.header_line,
            message: format!(
                "the log has a header ({} columns) but no data rows: nothing to inspect",
                log.headers.len()
            ),
        });
    }
    let times = time_columns(&cols);
    let vectors = group_vectors(&cols);
    let used: Vec<&str> = vectors
        .iter()
        .flat_map(|v| v.columns.iter().map(String::as_str))
        .chain(times.iter().map(|t| t.column.as_str()))
        .collect();
    let validity = cols
        .iter()
        .filter(|c| !used.contains(&c.name.as_str()))
        .filter_map(validity_column)
        .collect();
    let mut ins = Inspection {
        path: path.to_path_buf(),
        delimiter: log.layout.delimiter,
        detected: log.layout.detected,
        decimal_comma: comma,
        comment: log.layout.comment,
        header_line: log.header_line,
        columns: log.headers.clone(),
        rows,
        sampled: cols.first().map_or(0, |c| c.values.len()),
        times,
        vectors,
        validity,
        head_position: None,
        head_rotation: None,
        repeated_head: None,
        gaze: GazePlan::default(),
    };
    ins.head_position = ins.vectors.iter().position(|v| {
        matches!(v.kind, VectorKind::Position(_)) && is_head(&v.stem) && v.median_norm > 0.2
    });
    ins.head_rotation = ins.vectors.iter().position(|v| {
        is_head(&v.stem)
            && matches!(
                v.kind,
                VectorKind::Euler { .. } | VectorKind::Quaternion | VectorKind::QuaternionNoW
            )
    });
    ins.repeated_head = repeated_rows(&cols, &ins);
    ins.gaze = plan_gaze(&ins);
    Ok(ins)
}

/// Reads up to `SAMPLE_ROWS` rows into columns and counts the rest; also says whether numbers
/// use a decimal comma.
fn sample(log: &mut LogReader) -> Result<(Vec<Col>, u64, bool), GazeError> {
    let mut cols: Vec<Col> = log
        .headers
        .iter()
        .map(|h| Col {
            name: h.clone(),
            values: Vec::new(),
            text_rows: 0,
            texts: Vec::new(),
            distinct_text: BTreeMap::new(),
        })
        .collect();
    let may_comma = log.layout.delimiter != b',';
    let (mut rows, mut comma) = (0u64, 0usize);
    while let Some((record, _)) = log.next_row()? {
        rows += 1;
        if rows as usize > SAMPLE_ROWS {
            continue;
        }
        for (i, col) in cols.iter_mut().enumerate() {
            let field = record.get(i).unwrap_or(b"");
            let mut v = parse_number(field, false);
            if v.is_none() && may_comma {
                v = parse_number(field, true);
                comma += usize::from(v.is_some());
            }
            col.values.push(v.unwrap_or(f64::NAN));
            if v.is_none() {
                col.text_rows += 1;
                let text = String::from_utf8_lossy(field).into_owned();
                if col.distinct_text.len() < 32 || col.distinct_text.contains_key(&text) {
                    *col.distinct_text.entry(text.clone()).or_default() += 1;
                }
                if col.texts.len() < TEXT_SAMPLES {
                    col.texts.push(text);
                }
            }
        }
    }
    Ok((cols, rows, comma > 0))
}

impl Col {
    /// Mostly numbers (a stray text value or two allowed).
    fn numeric(&self) -> bool {
        self.text_rows * 100 <= self.values.len() && self.values.iter().any(|v| v.is_finite())
    }
}

/// The median of `v` (NaN when empty).
fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    crate::formats::check::quantile(&v, 0.5)
}

fn has_any(name: &str, words: &[&str]) -> bool {
    let n = name.to_ascii_lowercase();
    words.iter().any(|w| n.contains(w))
}

fn is_head(name: &str) -> bool {
    has_any(name, &["head", "helmet", "hmd", "camera", "headset"])
}

/// A unit written in the name: `x(mm)`, `time(100ns)`, `t_ms`.
fn unit_hint(name: &str) -> Option<String> {
    let n = name.trim().to_ascii_lowercase();
    if let (Some(a), true) = (n.rfind('('), n.ends_with(')')) {
        return Some(n[a + 1..n.len() - 1].trim().to_string());
    }
    let last = n.rsplit(['_', ' ', '.', '[']).next()?.trim_end_matches(']');
    ["s", "ms", "us", "ns", "mm", "cm", "m", "deg", "rad", "sec"]
        .contains(&last)
        .then(|| last.to_string())
}

/// The eye named by a stem: left/right words, an `L`/`R` token, or a trailing 0/1 (Pupil: eye0
/// is the right eye).
fn side_of(stem: &str) -> Option<Side> {
    let lower = stem.to_ascii_lowercase();
    if lower.contains("left") {
        return Some(Side::Left);
    }
    if lower.contains("right") {
        return Some(Side::Right);
    }
    let b = stem.as_bytes();
    if b.len() > 1 && b[b.len() - 2].is_ascii_lowercase() {
        match b[b.len() - 1] {
            b'L' => return Some(Side::Left),
            b'R' => return Some(Side::Right),
            _ => {}
        }
    }
    for token in stem.split(|c: char| !c.is_ascii_alphanumeric()) {
        match token {
            "L" | "l" => return Some(Side::Left),
            "R" | "r" => return Some(Side::Right),
            t if t.len() > 1
                && t.ends_with('0')
                && !t[..t.len() - 1].ends_with(|c: char| c.is_ascii_digit()) =>
            {
                return Some(Side::Right)
            }
            t if t.len() > 1
                && t.ends_with('1')
                && !t[..t.len() - 1].ends_with(|c: char| c.is_ascii_digit()) =>
            {
                return Some(Side::Left)
            }
            _ => {}
        }
    }
    None
}

/// Splits a column name into its group key (the name without its axis), display stem and axis
/// (x, y, z, w = 0..3): `a.x`, `a_x`, `a. x`, `aX`, `a.x(mm)`.
fn axis_of(name: &str) -> Option<(String, String, usize)> {
    let (base, unit) = match (name.rfind('('), name.ends_with(')')) {
        (Some(a), true) => (&name[..a], &name[a..]),
        _ => (name, ""),
    };
    let base = base.trim_end();
    let mut chars = base.chars().rev();
    let c = chars.next()?;
    let axis = "xyzw".find(c.to_ascii_lowercase())?;
    let stem = &base[..base.len() - 1];
    let ok = match chars.next() {
        None => true,
        Some(p) => {
            ". _-:".contains(p)
                || (c.is_ascii_uppercase() && (p.is_ascii_lowercase() || p.is_ascii_digit()))
        }
    };
    let display = stem.trim_end_matches(['.', ' ', '_', '-', ':']).to_string();
    ok.then(|| (format!("{stem}\u{0}{unit}"), display, axis))
}

/// Groups numeric columns into named triplets/quads and packed fields, then adjacent unnamed
/// columns whose rows are unit vectors; each is classified.
fn group_vectors(cols: &[Col]) -> Vec<Vector> {
    let mut groups: Vec<(String, String, [Option<usize>; 4])> = Vec::new();
    for (i, c) in cols.iter().enumerate().filter(|(_, c)| c.numeric()) {
        if let Some((key, stem, axis)) = axis_of(&c.name) {
            match groups.iter_mut().find(|g| g.0 == key) {
                Some(g) => g.2[axis] = g.2[axis].or(Some(i)),
                None => {
                    let mut slots = [None; 4];
                    slots[axis] = Some(i);
                    groups.push((key, stem, slots));
                }
            }
        }
    }
    let mut out = Vec::new();
    let mut taken = vec![false; cols.len()];
    for (_, stem, slots) in &groups {
        let idx: Vec<usize> = match slots {
            [Some(x), Some(y), Some(z), w] => [Some(*x), Some(*y), Some(*z), *w]
                .into_iter()
                .flatten()
                .collect(),
            _ => continue,
        };
        let rows = split_rows(cols, &idx);
        let names: Vec<String> = idx.iter().map(|&i| cols[i].name.clone()).collect();
        let hint = names.first().and_then(|n| unit_hint(n));
        if let Some(v) = classify(stem, names, false, &rows, hint.as_deref()) {
            idx.iter().for_each(|&i| taken[i] = true);
            out.push(v);
        }
    }
    for (i, c) in cols.iter().enumerate().filter(|(_, c)| !c.numeric()) {
        if let Some(v) = packed_vector(c) {
            taken[i] = true;
            out.push(v);
        }
    }
    // Adjacent columns without axis names: only unit vectors are trusted.
    let mut i = 0;
    while i + 3 <= cols.len() {
        let idx = [i, i + 1, i + 2];
        if idx.iter().all(|&j| !taken[j] && cols[j].numeric()) {
            let rows = split_rows(cols, &idx);
            let names: Vec<String> = idx.iter().map(|&j| cols[j].name.clone()).collect();
            if let Some(v) = classify(&cols[i].name, names, false, &rows, None) {
                if v.kind == VectorKind::Direction {
                    out.push(v);
                    i += 3;
                    continue;
                }
            }
        }
        i += 1;
    }
    same_unit_points(&mut out);
    out
}

/// A logger writes one length unit: gaze points read by magnitude take the eye positions' mm.
fn same_unit_points(vectors: &mut [Vector]) {
    let eye_mm = vectors.iter().any(|v| {
        v.kind == VectorKind::Position(Units::Mm)
            && has_any(&v.stem, &["origin", "center", "centre", "eye"])
    });
    for v in vectors
        .iter_mut()
        .filter(|v| has_any(&v.stem, &["point"]) && v.why.contains("by magnitude"))
    {
        if eye_mm && matches!(v.kind, VectorKind::Position(_)) {
            v.kind = VectorKind::Position(Units::Mm);
            v.why = format!(
                "median norm {:.3}: mm like this log's eye positions",
                v.median_norm
            );
        }
    }
}

/// The rows of the given columns as vectors (padded with NaN).
fn split_rows(cols: &[Col], idx: &[usize]) -> Vec<[f64; 4]> {
    let n = cols[idx[0]].values.len();
    (0..n)
        .map(|r| {
            let mut v = [f64::NAN; 4];
            for (k, &i) in idx.iter().enumerate() {
                v[k] = cols[i].values.get(r).copied().unwrap_or(f64::NAN);
            }
            v
        })
        .collect()
}

/// A text column whose fields hold `x,y,z` (or four numbers) packed.
fn packed_vector(c: &Col) -> Option<Vector> {
    let nonempty: Vec<&String> = c.texts.iter().filter(|t| !t.trim().is_empty()).collect();
    let first = nonempty.first()?;
    let mut out = [0.0; 4];
    let n = [3, 4]
        .into_iter()
        .find(|&n| parse_packed(first.as_bytes(), n, &mut out))?;
    let mut rows = Vec::new();
    for t in &nonempty {
        let mut v = [f64::NAN; 4];
        if !parse_packed(t.as_bytes(), n, &mut v) {
            return None;
        }
        rows.push(v);
    }
    let stem = c.name.clone();
    let hint = unit_hint(&stem);
    classify(&stem, vec![c.name.clone()], true, &rows, hint.as_deref())
}

/// Classifies vector rows by their norms, value ranges and name: unit directions, quaternions,
/// w-dropped quaternions, Euler angles, positions (with a unit guess) or all-zero.
fn classify(
    stem: &str,
    columns: Vec<String>,
    packed: bool,
    rows: &[[f64; 4]],
    hint: Option<&str>,
) -> Option<Vector> {
    let four = rows.iter().any(|r| r[3].is_finite());
    let n = if four { 4 } else { 3 };
    let finite: Vec<&[f64; 4]> = rows
        .iter()
        .filter(|r| r[..n].iter().all(|x| x.is_finite()))
        .collect();
    if finite.is_empty() {
        return None;
    }
    let norm = |r: &[f64; 4]| r[..n].iter().map(|x| x * x).sum::<f64>().sqrt();
    let norms: Vec<f64> = finite
        .iter()
        .map(|r| norm(r))
        .filter(|&x| x > 1e-9)
        .collect();
    let near_one = norms.iter().filter(|x| (**x - 1.0).abs() < 0.02).count();
    let median_norm = median(norms.clone());
    let max_abs = finite
        .iter()
        .flat_map(|r| r[..n].iter())
        .fold(0.0f64, |m, x| m.max(x.abs()));
    let min = finite
        .iter()
        .flat_map(|r| r[..n].iter())
        .fold(f64::INFINITY, |m, x| m.min(*x));
    let rot = has_any(
        stem,
        &["rot", "quat", "orient", "euler", "angle", "yaw", "pitch"],
    ) && !has_any(stem, &["pos", "origin", "point"]);
    let unit = !norms.is_empty() && near_one * 10 >= norms.len() * 9;
    let pct = |k: usize| 100.0 * k as f64 / norms.len().max(1) as f64;
    let (kind, why) = if norms.is_empty() {
        (VectorKind::Zero, "always 0 in the sample".to_string())
    } else if four && unit {
        (
            VectorKind::Quaternion,
            format!(
                "unit quaternions ({:.0}% of norms within 2% of 1)",
                pct(near_one)
            ),
        )
    } else if four {
        return None;
    } else if unit && !rot {
        (
            VectorKind::Direction,
            format!(
                "unit vectors ({:.0}% of norms within 2% of 1)",
                pct(near_one)
            ),
        )
    } else if rot && max_abs <= 1.0 + 1e-6 {
        (
            VectorKind::QuaternionNoW,
            format!("norms below 1 (median {median_norm:.3}): a quaternion with w dropped?"),
        )
    } else if rot && max_abs <= 2.0 * std::f64::consts::PI + 1e-6 {
        (
            VectorKind::Euler { degrees: false },
            "values within [-2pi, 2pi]: Euler angles in radians?".to_string(),
        )
    } else if rot || (min >= 0.0 && max_abs < 360.0 && max_abs > 180.0) {
        let range = if min >= 0.0 && max_abs < 360.0 {
            "[0, 360)"
        } else {
            "[-180, 180]"
        };
        (
            VectorKind::Euler { degrees: true },
            format!("values in {range} (max |v| {max_abs:.1}): Euler angles in degrees"),
        )
    } else {
        let (u, why) = length_unit(stem, hint, median_norm);
        (
            VectorKind::Position(u),
            format!("median norm {median_norm:.3}: {why}"),
        )
    };
    Some(Vector {
        stem: stem.to_string(),
        columns,
        packed,
        kind,
        median_norm,
        side: side_of(stem),
        why,
    })
}

/// The length unit of a position from a name hint or its magnitude: a head ~1.6 m up, an eye
/// origin ~30 mm from the head, a gaze point 0.3 to 3 m away.
fn length_unit(stem: &str, hint: Option<&str>, norm: f64) -> (Units, String) {
    match hint {
        Some("mm") => return (Units::Mm, "the name says mm".into()),
        Some("cm") => return (Units::Cm, "the name says cm".into()),
        Some("m") => return (Units::M, "the name says m".into()),
        _ => {}
    }
    // The norm from which the values must be cm, then mm, for the role to be plausible.
    let (cm_from, mm_from, role) =
        if has_any(stem, &["origin", "center", "centre", "pupil", "eye"]) && !is_head(stem) {
            (
                10.0,
                10.0,
                "an eye position (~30 mm from the head, or metres in the world)",
            )
        } else if has_any(stem, &["point"]) {
            (20.0, 200.0, "a gaze point (0.3 to 3 m away)")
        } else {
            (50.0, 500.0, "a position (a head is ~1.6 m up)")
        };
    let u = if norm >= mm_from {
        Units::Mm
    } else if norm >= cm_from {
        Units::Cm
    } else {
        Units::M
    };
    (u, format!("{} by magnitude, read as {role}", u.name()))
}

/// Time columns: a named clock or a monotonic column, with the unit that makes its median step
/// a plausible eye-tracker rate (30..1200 Hz); best first.
fn time_columns(cols: &[Col]) -> Vec<TimeColumn> {
    let mut out: Vec<(bool, bool, TimeColumn)> = Vec::new();
    for c in cols {
        let named = has_any(&c.name, &["time", "stamp", "clock", "date"])
            || ["t", "ts"].contains(&c.name.to_ascii_lowercase().as_str());
        let t = if c.numeric() {
            numeric_time(c, named)
        } else {
            datetime_time(c)
        };
        if let Some(t) = t {
            let positive = c.values.iter().all(|v| v.is_nan() || *v >= 0.0);
            out.push((!named, !positive, t));
        }
    }
    if out.iter().any(|t| !t.0) {
        out.retain(|t| !t.0);
    }
    // Stable: file order among equals; non-negative clocks first.
    out.sort_by_key(|t| t.1);
    out.into_iter().map(|t| t.2).collect()
}

/// Median positive step and share of non-decreasing steps.
fn steps(values: &[f64]) -> Option<f64> {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let d: Vec<f64> = v.windows(2).map(|w| w[1] - w[0]).collect();
    let forward = d.iter().filter(|x| **x >= 0.0).count();
    let moving = d.iter().filter(|x| **x > 0.0).count();
    (d.len() >= 2 && forward * 100 >= d.len() * 95 && moving * 2 >= d.len())
        .then(|| median(d.into_iter().filter(|x| *x > 0.0).collect()))
}

/// A numeric clock: the unit from the name, else the one whose rate is plausible (magnitude
/// breaking ties: ~6e17 .NET ticks, ~1.6e18 ns since 1970).
fn numeric_time(c: &Col, named: bool) -> Option<TimeColumn> {
    let step = steps(&c.values)?;
    let frame_counter = c.values.iter().all(|v| !v.is_finite() || v.fract() == 0.0) && step == 1.0;
    if frame_counter || !(named || step.fract() != 0.0) {
        return None;
    }
    let magnitude = median(c.values.iter().map(|v| v.abs()).collect());
    let units = [
        (TimeUnit::S, "s"),
        (TimeUnit::Ms, "ms"),
        (TimeUnit::Us, "us"),
        (TimeUnit::Ticks100ns, "100ns"),
        (TimeUnit::Ns, "ns"),
    ];
    let hint = unit_hint(&c.name).map(|h| {
        if h == "sec" {
            "s".into()
        } else {
            h.replace('µ', "u")
        }
    });
    let rate = |u: TimeUnit| 1.0 / (step * u.seconds());
    let plausible = |u: TimeUnit| (30.0..=1200.0).contains(&rate(u));
    let (unit, why) = if let Some((u, _)) = units.iter().find(|(_, n)| Some(*n) == hint.as_deref())
    {
        (*u, format!("the name says {}", hint.unwrap_or_default()))
    } else {
        let epoch = |u: TimeUnit| {
            (magnitude * u.seconds() / 1.6e9 - 1.0).abs() < 0.9
                || (u == TimeUnit::Ticks100ns && (magnitude / 6.3e17 - 1.0).abs() < 0.2)
        };
        let mut ok: Vec<TimeUnit> = units
            .iter()
            .map(|u| u.0)
            .filter(|&u| plausible(u))
            .collect();
        ok.sort_by_key(|&u| (!epoch(u), ((rate(u) / 120.0).ln().abs() * 100.0) as i64));
        let u = *ok.first()?;
        let what = match u {
            TimeUnit::Ticks100ns if epoch(u) => {
                format!("values ~{magnitude:.1e}: .NET DateTime ticks")
            }
            _ if epoch(u) => format!("values ~{magnitude:.1e}: {} since 1970", unit_name(u)),
            _ => format!("values ~{magnitude:.3e}"),
        };
        (
            u,
            format!("{what}; the unit making the step a 30..1200 Hz rate"),
        )
    };
    let step_s = step * unit.seconds();
    Some(TimeColumn {
        column: c.name.clone(),
        unit,
        format: None,
        step_s,
        rate_hz: 1.0 / step_s,
        why,
    })
}

/// Wall-clock text (`06/21/2021 17:14:49.439`): the first chrono format parsing every sample.
fn datetime_time(c: &Col) -> Option<TimeColumn> {
    const FORMATS: [&str; 7] = [
        "%Y-%m-%d %H:%M:%S%.f",
        "%Y-%m-%dT%H:%M:%S%.f",
        "%m/%d/%Y %H:%M:%S%.f",
        "%d/%m/%Y %H:%M:%S%.f",
        "%d.%m.%Y %H:%M:%S%.f",
        "%Y/%m/%d %H:%M:%S%.f",
        "%d-%m-%Y %H:%M:%S%.f",
    ];
    let texts: Vec<&str> = c
        .texts
        .iter()
        .map(|t| t.trim())
        .filter(|t| !t.is_empty())
        .collect();
    if texts.len() < 3 {
        return None;
    }
    let parse = |f: &str| -> Option<Vec<f64>> {
        texts
            .iter()
            .map(|t| {
                let d = chrono::NaiveDateTime::parse_from_str(t, f).ok()?;
                Some(d.and_utc().timestamp_nanos_opt()? as f64)
            })
            .collect()
    };
    let (format, ns) = FORMATS.iter().find_map(|f| parse(f).map(|v| (*f, v)))?;
    let step_s = steps(&ns)? * 1e-9;
    let ambiguous = format.starts_with("%m/%d") && parse("%d/%m/%Y %H:%M:%S%.f").is_some();
    let why = format!(
        "wall-clock text like {:?}{}",
        texts[0],
        if ambiguous {
            " (day and month are ambiguous: month first assumed)"
        } else {
            ""
        }
    );
    Some(TimeColumn {
        column: c.name.clone(),
        unit: TimeUnit::Datetime,
        format: Some(format.into()),
        step_s,
        rate_hz: 1.0 / step_s,
        why,
    })
}

fn unit_name(u: TimeUnit) -> &'static str {
    match u {
        TimeUnit::S => "s",
        TimeUnit::Ms => "ms",
        TimeUnit::Us => "us",
        TimeUnit::Ns => "ns",
        TimeUnit::Ticks100ns => "ticks100ns",
        TimeUnit::Datetime => "datetime",
    }
}

/// How strongly a name suggests a validity flag (0: not at all).
fn validity_score(name: &str) -> u8 {
    let n = name.to_ascii_lowercase();
    if n.contains("valid") || n.contains("status") || n.contains("conf") {
        3
    } else if n.contains("track") {
        2
    } else {
        u8::from(n.contains("state") || n.contains("flag"))
    }
}

/// A validity-like column: few integer codes, True/False words, or a named confidence in [0, 1].
fn validity_column(c: &Col) -> Option<Validity> {
    let score = validity_score(&c.name);
    let side = side_of(&c.name);
    let mut counts: Vec<(String, usize)>;
    let kind;
    if c.numeric() {
        let finite: Vec<f64> = c.values.iter().copied().filter(|v| v.is_finite()).collect();
        let (lo, hi) = finite
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
        if finite.iter().all(|v| v.fract() == 0.0 && v.abs() < 1e9) {
            let mut m: BTreeMap<i64, usize> = BTreeMap::new();
            finite
                .iter()
                .for_each(|v| *m.entry(*v as i64).or_default() += 1);
            if m.len() > 8 || (m.len() < 2 && score < 3) {
                return None;
            }
            counts = m.into_iter().map(|(k, n)| (k.to_string(), n)).collect();
            kind = ValidityKind::Codes;
        } else if lo >= 0.0
            && hi <= 1.0
            && (score == 3 || has_any(&c.name, &["stabil", "quality", "prob"]))
        {
            counts = vec![
                (format!("min {lo:.3}"), 0),
                (format!("median {:.3}", median(finite.clone())), 0),
                (format!("max {hi:.3}"), 0),
            ];
            kind = ValidityKind::Confidence;
        } else {
            return None;
        }
    } else {
        let words = ["true", "false", "t", "f", "yes", "no"];
        let all_words = !c.distinct_text.is_empty()
            && c.distinct_text
                .keys()
                .all(|k| words.contains(&k.trim().to_ascii_lowercase().as_str()));
        if !all_words || c.text_rows * 100 < c.values.len() * 99 {
            return None;
        }
        counts = c
            .distinct_text
            .iter()
            .map(|(k, n)| (k.clone(), *n))
            .collect();
        kind = ValidityKind::Words;
    }
    counts.sort_by_key(|c| std::cmp::Reverse(c.1));
    Some(Validity {
        column: c.name.clone(),
        kind,
        counts,
        side,
    })
}

/// Share of consecutive sampled rows whose head pose columns all repeat exactly.
fn repeated_rows(cols: &[Col], ins: &Inspection) -> Option<f64> {
    let names: Vec<&String> = [ins.head_position, ins.head_rotation]
        .into_iter()
        .flatten()
        .flat_map(|i| ins.vectors[i].columns.iter())
        .collect();
    let idx: Vec<&Col> = cols.iter().filter(|c| names.contains(&&c.name)).collect();
    let n = idx.first()?.values.len();
    if n < 2 || idx.iter().any(|c| c.text_rows > 0) {
        return None;
    }
    let same = (1..n)
        .filter(|&r| {
            idx.iter()
                .all(|c| c.values[r].to_bits() == c.values[r - 1].to_bits())
        })
        .count();
    Some(same as f64 / (n - 1) as f64)
}

/// Length of the common prefix of two names (case-insensitive).
fn common_prefix(a: &str, b: &str) -> usize {
    a.bytes()
        .zip(b.bytes())
        .take_while(|(x, y)| x.eq_ignore_ascii_case(y))
        .count()
}

/// Picks the gaze rays: a combined direction, else a combined gaze point, else per-eye rays;
/// each with the best matching origin and validity columns.
fn plan_gaze(ins: &Inspection) -> GazePlan {
    let v = &ins.vectors;
    let head = |i: usize| Some(i) == ins.head_position || Some(i) == ins.head_rotation;
    let not_gaze = |s: &str| is_head(s) || has_any(s, &["controller", "hand", "avatar", "guide"]);
    let dir_score = |s: &str| {
        2 * u8::from(has_any(s, &["gaze"]))
            + 2 * u8::from(has_any(s, &["combine", "cyclop"]))
            + u8::from(has_any(s, &["eye", "dir", "forward", "vector", "normal"]))
    };
    let best = |kind: fn(&VectorKind) -> bool, side: Option<Side>| {
        (0..v.len())
            .filter(|&i| kind(&v[i].kind) && v[i].side == side && !head(i) && !not_gaze(&v[i].stem))
            .max_by_key(|&i| (dir_score(&v[i].stem), std::cmp::Reverse(i)))
    };
    let is_dir: fn(&VectorKind) -> bool = |k| *k == VectorKind::Direction;
    let is_point: fn(&VectorKind) -> bool = |k| matches!(k, VectorKind::Position(_));
    let origin = |d: usize, world: bool| {
        (0..v.len())
            .filter(|&i| {
                matches!(v[i].kind, VectorKind::Position(_) | VectorKind::Zero)
                    && v[i].side == v[d].side
                    && !head(i)
                    && !not_gaze(&v[i].stem)
            })
            .filter(|&i| {
                has_any(&v[i].stem, &["origin", "center", "centre", "pos", "eye"])
                    || common_prefix(&v[i].stem, &v[d].stem) >= 4
            })
            .filter(|&i| world || metres(&v[i]) < 0.2)
            .max_by_key(|&i| (common_prefix(&v[i].stem, &v[d].stem), std::cmp::Reverse(i)))
    };
    let valid = |side: Option<Side>, near: &str| -> Vec<usize> {
        let pick = |s: Option<Side>| {
            (0..ins.validity.len())
                .filter(|&i| {
                    ins.validity[i].side == s
                        && validity_score(&ins.validity[i].column)
                            >= if s.is_some() { 1 } else { 3 }
                })
                .filter(|&i| {
                    ins.validity[i].kind != ValidityKind::Words
                        || validity_score(&ins.validity[i].column) >= 2
                })
                .max_by_key(|&i| {
                    (
                        validity_score(&ins.validity[i].column),
                        common_prefix(&ins.validity[i].column, near),
                    )
                })
        };
        match (side, pick(side)) {
            (_, Some(i)) => vec![i],
            (None, None) => [pick(Some(Side::Left)), pick(Some(Side::Right))]
                .into_iter()
                .flatten()
                .collect(),
            _ => Vec::new(),
        }
    };
    let no_head = ins.head_position.is_none() && ins.head_rotation.is_none();
    let ray = |d: usize, side| {
        let world_origin = origin(d, true).filter(|&o| metres(&v[o]) > 0.5);
        let world = no_head && (world_origin.is_some() || has_any(&v[d].stem, &["world"]));
        let o = if world {
            world_origin
        } else {
            origin(d, false)
        };
        (
            world,
            RayPlan {
                origin: o,
                direction: Some(d),
                point: None,
                valid: valid(side, &v[d].stem),
            },
        )
    };
    let unit_of = |r: &RayPlan| match r.origin.or(r.point).map(|i| v[i].kind) {
        Some(VectorKind::Position(u)) => u,
        _ => Units::M,
    };
    if let Some(d) = best(is_dir, None) {
        let (world, r) = ray(d, None);
        return GazePlan {
            world,
            unit: unit_of(&r),
            combined: Some(r),
            eyes: None,
        };
    }
    if let Some(p) = best(is_point, None).filter(|&p| has_any(&v[p].stem, &["point"])) {
        let r = RayPlan {
            point: Some(p),
            valid: valid(None, &v[p].stem),
            ..RayPlan::default()
        };
        return GazePlan {
            world: false,
            unit: unit_of(&r),
            combined: Some(r),
            eyes: None,
        };
    }
    if let (Some(l), Some(r)) = (
        best(is_dir, Some(Side::Left)),
        best(is_dir, Some(Side::Right)),
    ) {
        let ((world, l), (_, r)) = (ray(l, Some(Side::Left)), ray(r, Some(Side::Right)));
        return GazePlan {
            world,
            unit: unit_of(&l),
            combined: None,
            eyes: Some((l, r)),
        };
    }
    GazePlan::default()
}

/// A position's median norm in metres.
fn metres(v: &Vector) -> f64 {
    match v.kind {
        VectorKind::Position(u) => v.median_norm * u.to_metres(),
        _ => 0.0,
    }
}

/// A TOML string.
fn q(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// A vector's columns as a profile value: the packed column or `[x, y, z(, w)]`.
fn cols_toml(v: &Vector) -> String {
    if v.packed {
        return q(&v.columns[0]);
    }
    let c: Vec<String> = v.columns.iter().map(|c| q(c)).collect();
    format!("[{}]", c.join(", "))
}

impl VectorKind {
    fn describe(&self) -> String {
        match self {
            VectorKind::Direction => "unit vectors (directions)".into(),
            VectorKind::Quaternion => "quaternion (x, y, z, w)".into(),
            VectorKind::QuaternionNoW => "quaternion with w dropped?".into(),
            VectorKind::Euler { degrees } => {
                format!("Euler angles ({})", if *degrees { "deg" } else { "rad" })
            }
            VectorKind::Position(u) => format!("position ({})", u.name()),
            VectorKind::Zero => "always zero".into(),
        }
    }
}

impl Inspection {
    /// A human-readable account of what was found.
    pub fn report(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "log: {}", self.path.display());
        let how = if self.detected {
            "detected from the header line"
        } else {
            "given"
        };
        let _ = writeln!(
            s,
            "separator: {:?} ({how}){}",
            delimiter_name(self.delimiter),
            if self.decimal_comma {
                ", decimal comma"
            } else {
                ""
            }
        );
        let _ = writeln!(
            s,
            "header: line {}, {} columns",
            self.header_line,
            self.columns.len()
        );
        let _ = writeln!(
            s,
            "rows: {} (statistics from the first {})",
            self.rows, self.sampled
        );
        heading(&mut s, "time columns", self.times.is_empty());
        for t in &self.times {
            let _ = writeln!(
                s,
                "  {}: unit {}, median step {:.3} ms -> {:.1} Hz ({})",
                t.column,
                unit_name(t.unit),
                t.step_s * 1e3,
                t.rate_hz,
                t.why
            );
        }
        heading(&mut s, "vectors", self.vectors.is_empty());
        for v in &self.vectors {
            let side = match v.side {
                Some(Side::Left) => ", left",
                Some(Side::Right) => ", right",
                None => "",
            };
            let packed = if v.packed {
                "packed in one field, "
            } else {
                ""
            };
            let _ = writeln!(
                s,
                "  {} [{}]: {packed}{}{side}: {}",
                v.stem,
                v.columns.join(", "),
                v.kind.describe(),
                v.why
            );
        }
        heading(&mut s, "validity-like columns", self.validity.is_empty());
        for c in &self.validity {
            let values: Vec<String> = c
                .counts
                .iter()
                .map(|(k, n)| {
                    if c.kind == ValidityKind::Confidence {
                        k.clone()
                    } else {
                        format!("{k}: {n}")
                    }
                })
                .collect();
            let kind = match c.kind {
                ValidityKind::Codes => "codes",
                ValidityKind::Words => "words",
                ValidityKind::Confidence => "confidence",
            };
            let _ = writeln!(s, "  {}: {kind} {}", c.column, values.join(", "));
        }
        let name = |i: Option<usize>| {
            i.map(|i| {
                format!(
                    "{} ({})",
                    self.vectors[i].stem,
                    self.vectors[i].kind.describe()
                )
            })
        };
        match (name(self.head_position), name(self.head_rotation)) {
            (None, None) => {
                let _ = writeln!(
                    s,
                    "head pose: none in this log{}",
                    if self.gaze.world {
                        " (gaze looks like world rays)"
                    } else {
                        " (needs --pose)"
                    }
                );
            }
            (p, r) => {
                let _ = writeln!(
                    s,
                    "head pose: position {}, rotation {}",
                    p.unwrap_or_else(|| "none".into()),
                    r.unwrap_or_else(|| "none".into())
                );
            }
        }
        if let Some(f) = self.repeated_head {
            let _ = writeln!(
                s,
                "repeated head poses: {:.1}% of consecutive rows repeat the head pose exactly",
                f * 100.0
            );
        }
        let ray = |r: &RayPlan| {
            let parts: Vec<String> = [
                ("origin", r.origin),
                ("direction", r.direction),
                ("point", r.point),
            ]
            .iter()
            .filter_map(|(k, i)| i.map(|i| format!("{k} {}", self.vectors[i].stem)))
            .chain(
                r.valid
                    .iter()
                    .map(|&i| format!("valid {}", self.validity[i].column)),
            )
            .collect();
            parts.join(", ")
        };
        let space = if self.gaze.world { "world" } else { "head" };
        match (&self.gaze.combined, &self.gaze.eyes) {
            (Some(r), _) => {
                let _ = writeln!(s, "gaze ({space} space): {}", ray(r));
            }
            (None, Some((l, r))) => {
                let _ = writeln!(
                    s,
                    "gaze ({space} space), per eye, no combined ray: left {}; right {}",
                    ray(l),
                    ray(r)
                );
            }
            _ => {
                let _ = writeln!(s, "gaze: no gaze direction or gaze point found");
            }
        }
        s
    }

    /// The drafted profile, every frame a placeholder that must be filled in before it parses.
    pub fn draft(&self) -> String {
        self.draft_with_frame(FRAME_PLACEHOLDER)
    }

    /// The drafted profile with every frame set to `frame` (a TOML value, e.g. `"\"unity\""`).
    pub fn draft_with_frame(&self, frame: &str) -> String {
        let mut s = String::new();
        let file = self.path.file_name().map_or_else(
            || self.path.display().to_string(),
            |f| f.to_string_lossy().into_owned(),
        );
        let _ = writeln!(
            s,
            "# Log profile drafted by `meshgaze inspect` from {file}."
        );
        let _ = writeln!(
            s,
            "# Lines marked CHECK are guesses; every `frame` must be filled in."
        );
        let _ = writeln!(s, "description = {}\n", q(&format!("drafted from {file}")));
        self.draft_table(&mut s);
        self.draft_time(&mut s);
        let frame_line = |s: &mut String| {
            let _ = writeln!(s, "frame = {frame}  {FRAME_CHECK}");
        };
        if !self.gaze.world {
            self.draft_head(&mut s, &frame_line);
        }
        let _ = writeln!(s, "[gaze]");
        let why = if self.gaze.world {
            "no head pose and the origins lie far from the head: world rays"
        } else {
            "rays relative to the head pose"
        };
        let _ = writeln!(
            s,
            "space = {}  # CHECK: {why}",
            q(if self.gaze.world { "world" } else { "head" })
        );
        if self.gaze.world {
            frame_line(&mut s);
        }
        let _ = writeln!(
            s,
            "unit = {}  # CHECK: unit of origin and point",
            q(self.gaze.unit.name())
        );
        match (&self.gaze.combined, &self.gaze.eyes) {
            (Some(r), _) => self.draft_ray(&mut s, r),
            (None, Some((l, r))) => {
                let _ = writeln!(
                    s,
                    "combine = \"cyclopean\"  # CHECK: per-eye rays and no combined one"
                );
                let _ = writeln!(s, "\n[gaze.left]");
                self.draft_ray(&mut s, l);
                let _ = writeln!(s, "\n[gaze.right]");
                self.draft_ray(&mut s, r);
            }
            _ => {
                let _ = writeln!(
                    s,
                    "# CHECK: no gaze columns found: add direction = [...] or point = [...]"
                );
            }
        }
        s
    }

    fn draft_table(&self, s: &mut String) {
        let _ = writeln!(s, "[table]");
        let d = if self.delimiter == b'\t' {
            "\"\\t\"".to_string()
        } else {
            q(&(self.delimiter as char).to_string())
        };
        let _ = writeln!(
            s,
            "delimiter = {d}  # CHECK: detected from the header line ({} fields)",
            self.columns.len()
        );
        if self.decimal_comma {
            let _ = writeln!(s, "decimal = \",\"  # CHECK: numbers like 1,5 were seen");
        }
        if let Some(c) = self.comment {
            let _ = writeln!(
                s,
                "comment = {}  # CHECK: the log opens with comment lines",
                q(&(c as char).to_string())
            );
        }
        if self.header_line > 1 {
            let _ = writeln!(
                s,
                "header_row = {}  # CHECK: the first line that is not a comment",
                self.header_line
            );
        }
        s.push('\n');
    }

    fn draft_time(&self, s: &mut String) {
        let _ = writeln!(s, "[time]");
        match self.times.first() {
            Some(t) => {
                let _ = writeln!(s, "column = {}  # CHECK: {} time column(s) found; this is the first plausible clock", q(&t.column), self.times.len());
                let _ = writeln!(
                    s,
                    "unit = {}  # CHECK: {}; median step {:.3} ms = {:.1} Hz",
                    q(unit_name(t.unit)),
                    t.why,
                    t.step_s * 1e3,
                    t.rate_hz
                );
                if let Some(f) = &t.format {
                    let _ = writeln!(s, "format = {}  # CHECK: parses every sampled value", q(f));
                }
            }
            None => {
                let _ = writeln!(
                    s,
                    "column = \"FILL IN\"  # CHECK: no increasing time column found"
                );
                let _ = writeln!(
                    s,
                    "unit = \"s\"  # CHECK: s, ms, us, ns, ticks100ns or datetime"
                );
            }
        }
        s.push('\n');
    }

    fn draft_head(&self, s: &mut String, frame_line: &dyn Fn(&mut String)) {
        let _ = writeln!(s, "[head]");
        frame_line(s);
        if self.head_position.is_none() && self.head_rotation.is_none() {
            let _ = writeln!(s, "from = \"pose-log\"  # CHECK: no head pose columns in this log: give the pose with --pose FILE");
            s.push('\n');
            return;
        }
        if let Some(v) = self.head_position.map(|i| &self.vectors[i]) {
            if let VectorKind::Position(u) = v.kind {
                let _ = writeln!(s, "unit = {}  # CHECK: {}", q(u.name()), v.why);
            }
            let _ = writeln!(s, "position = {}  # CHECK: head-like name", cols_toml(v));
        }
        if let Some(v) = self.head_rotation.map(|i| &self.vectors[i]) {
            let line = match v.kind {
                VectorKind::Quaternion => format!("{{ quaternion = {} }}", cols_toml(v)),
                VectorKind::QuaternionNoW => {
                    format!("{{ quaternion = {}, w = \"derive\" }}", cols_toml(v))
                }
                VectorKind::Euler { degrees } => format!(
                    "{{ euler = {}, order = \"ZXY\", unit = {} }}",
                    cols_toml(v),
                    q(if degrees { "deg" } else { "rad" })
                ),
                _ => String::new(),
            };
            let order = if matches!(v.kind, VectorKind::Euler { .. }) {
                "; the Euler order is not in the log (ZXY is Unity's)"
            } else {
                ""
            };
            let _ = writeln!(s, "rotation = {line}  # CHECK: {}{order}", v.why);
        }
        s.push('\n');
    }

    fn draft_ray(&self, s: &mut String, r: &RayPlan) {
        for (key, i) in [
            ("origin", r.origin),
            ("direction", r.direction),
            ("point", r.point),
        ] {
            if let Some(v) = i.map(|i| &self.vectors[i]) {
                let _ = writeln!(s, "{key} = {}  # CHECK: {} {}", cols_toml(v), v.stem, v.why);
            }
        }
        let conds: Vec<String> = r
            .valid
            .iter()
            .map(|&i| condition(&self.validity[i]))
            .collect();
        let why: Vec<String> = r
            .valid
            .iter()
            .map(|&i| {
                let c = &self.validity[i];
                let counts: Vec<String> = c
                    .counts
                    .iter()
                    .take(6)
                    .map(|(k, n)| {
                        if c.kind == ValidityKind::Confidence {
                            k.clone()
                        } else {
                            format!("{k}: {n}")
                        }
                    })
                    .collect();
                format!("{} has {}", c.column, counts.join(", "))
            })
            .collect();
        match conds.len() {
            0 => {}
            1 => {
                let _ = writeln!(s, "valid = {}  # CHECK: {}", conds[0], why.join("; "));
            }
            _ => {
                let _ = writeln!(
                    s,
                    "valid = [{}]  # CHECK: {}",
                    conds.join(", "),
                    why.join("; ")
                );
            }
        }
    }
}

/// A validity condition: the largest code, the truthy words seen, or a confidence minimum.
fn condition(c: &Validity) -> String {
    let col = q(&c.column);
    match c.kind {
        ValidityKind::Codes => {
            let max = c
                .counts
                .iter()
                .filter_map(|(k, _)| k.parse::<i64>().ok())
                .max()
                .unwrap_or(1);
            format!("{{ column = {col}, equals = [{max}] }}")
        }
        ValidityKind::Words => {
            let t: Vec<String> = c
                .counts
                .iter()
                .map(|(k, _)| k.trim())
                .filter(|k| ["true", "t", "yes"].contains(&k.to_ascii_lowercase().as_str()))
                .map(q)
                .collect();
            format!("{{ column = {col}, true = [{}] }}", t.join(", "))
        }
        ValidityKind::Confidence => format!("{{ column = {col}, min = 0.6 }}"),
    }
}

/// A report section's title line, `none found` when it is empty.
fn heading(s: &mut String, title: &str, empty: bool) {
    let _ = writeln!(s, "{title}:{}", if empty { " none found" } else { "" });
}

#[cfg(test)]
#[path = "inspect_tests.rs"]
mod tests;

//! A profile resolved against a log's header: every named column found (or a located error),
//! and the per-row reads of numbers, vectors, rotations and validity conditions.

use glam::{DQuat, DVec3};

use super::load::Profile;
use super::rotation::{check_unit, derive_w, signed_axis, EulerOrder, QuatCheck};
use super::spec::{Columns, Condition, Conditions, DirectionSpec, RaySpec, RotationSpec};
use super::table::{parse_number, parse_packed};
use crate::GazeError;

/// A column of the log and the profile line that named it.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    pub index: usize,
    pub line: usize,
}

/// A vector of `n` parts: one column each, or one packed `"x,y,z"` field.
#[derive(Debug, Clone)]
pub enum VecSrc {
    Split(Vec<Field>),
    Packed(Field, usize),
}

impl VecSrc {
    pub fn first(&self) -> Field {
        match self {
            VecSrc::Split(v) => v[0],
            VecSrc::Packed(f, _) => *f,
        }
    }
}

/// A rotation read from a row.
#[derive(Debug, Clone)]
pub enum RotSrc {
    Quaternion(VecSrc),
    DeriveW(VecSrc),
    Euler {
        src: VecSrc,
        order: EulerOrder,
        degrees: bool,
    },
}

/// A gaze direction read from a row.
#[derive(Debug, Clone)]
pub enum DirSrc {
    Vector(VecSrc),
    Rotation { quat: VecSrc, forward: DVec3 },
    Point(VecSrc),
}

/// One eye's (or the combined) ray: origin (scaled to metres), direction, validity.
#[derive(Debug, Clone)]
pub struct RaySrc {
    pub origin: Option<VecSrc>,
    pub direction: DirSrc,
    pub valid: Vec<Test>,
}

/// One validity test on a column.
#[derive(Debug, Clone)]
pub struct Test {
    pub field: Field,
    pub kind: TestKind,
}

#[derive(Debug, Clone)]
pub enum TestKind {
    /// Numbers compare as numbers, text as trimmed text.
    Equals(Vec<f64>, Vec<String>),
    Truthy(Vec<String>),
    Min(f64),
    AllBits(u64),
}

/// Why a read failed: missing fields (a short row: the sample is invalid) or a field that is
/// not what the profile says (an error).
pub enum Miss {
    Short,
    Bad(GazeError),
}

impl From<GazeError> for Miss {
    fn from(e: GazeError) -> Miss {
        Miss::Bad(e)
    }
}

/// The resolver and reader: the profile, the log's path and header.
pub struct Resolver<'a> {
    pub profile: &'a Profile,
    pub log: &'a std::path::Path,
    pub headers: &'a [String],
    pub header_line: u64,
    pub decimal_comma: bool,
}

impl Resolver<'_> {
    /// The error for field `f` on log line `line`.
    pub fn mismatch(&self, line: u64, f: Field, message: impl Into<String>) -> GazeError {
        GazeError::Mismatch {
            profile: self.profile.source.clone(),
            profile_line: f.line,
            log: self.log.to_path_buf(),
            log_line: line,
            column: self.headers.get(f.index).cloned().unwrap_or_default(),
            message: message.into(),
        }
    }

    // === Resolve column names against the header
    pub fn column(&self, name: &str, key: &str) -> Result<Field, GazeError> {
        let line = self.key_line(name, key);
        match self.headers.iter().position(|h| h == name) {
            Some(index) => Ok(Field { index, line }),
            None => Err(GazeError::Mismatch {
                profile: self.profile.source.clone(),
                profile_line: line,
                log: self.log.to_path_buf(),
                log_line: self.header_line,
                column: name.to_string(),
                message: format!(
                    "no such column in the header ({} columns: {})",
                    self.headers.len(),
                    preview(self.headers)
                ),
            }),
        }
    }

    /// The profile line naming column `name` (else the line of `key`).
    fn key_line(&self, name: &str, key: &str) -> usize {
        let quoted = format!("\"{name}\"");
        self.profile
            .text
            .lines()
            .position(|l| l.contains(&quoted))
            .map(|i| i + 1)
            .unwrap_or_else(|| self.profile.line_of(key))
    }

    pub fn vector(&self, c: &Columns, n: usize, key: &str) -> Result<VecSrc, GazeError> {
        Ok(match c {
            Columns::Packed(name) => VecSrc::Packed(self.column(name, key)?, n),
            Columns::Split(names) => VecSrc::Split(
                names
                    .iter()
                    .map(|name| self.column(name, key))
                    .collect::<Result<_, _>>()?,
            ),
        })
    }

    pub fn rotation(&self, r: &RotationSpec) -> Result<RotSrc, GazeError> {
        Ok(match r {
            RotationSpec::Quaternion(q) if q.w.is_some() => {
                RotSrc::DeriveW(self.vector(&q.quaternion, 3, "quaternion")?)
            }
            RotationSpec::Quaternion(q) => {
                RotSrc::Quaternion(self.vector(&q.quaternion, 4, "quaternion")?)
            }
            RotationSpec::Euler(e) => RotSrc::Euler {
                src: self.vector(&e.euler, 3, "euler")?,
                order: EulerOrder::parse(&e.order).unwrap_or(EulerOrder::UNITY),
                degrees: e.unit == "deg",
            },
        })
    }

    pub fn ray(&self, r: &RaySpec) -> Result<RaySrc, GazeError> {
        let direction = match (&r.direction, &r.point) {
            (Some(DirectionSpec::Vector(v)), _) => {
                DirSrc::Vector(self.vector(v, 3, "direction")?)
            }
            (Some(DirectionSpec::Rotation(q)), _) => DirSrc::Rotation {
                quat: self.vector(&q.quaternion, 4, "quaternion")?,
                forward: signed_axis(&q.forward).unwrap_or(glam::DVec3::Z),
            },
            (None, Some(p)) => DirSrc::Point(self.vector(p, 3, "point")?),
            (None, None) => {
                return Err(self
                    .profile
                    .error("direction", "gaze", "needs direction or point"))
            }
        };
        Ok(RaySrc {
            origin: r
                .origin
                .as_ref()
                .map(|o| self.vector(o, 3, "origin"))
                .transpose()?,
            direction,
            valid: self.tests(r.valid.as_ref())?,
        })
    }

    pub fn tests(&self, c: Option<&Conditions>) -> Result<Vec<Test>, GazeError> {
        c.map(Conditions::list)
            .unwrap_or_default()
            .into_iter()
            .map(|c| self.test(c))
            .collect()
    }

    fn test(&self, c: &Condition) -> Result<Test, GazeError> {
        let field = self.column(&c.column, "valid")?;
        let given = [
            c.equals.is_some(),
            c.truthy.is_some(),
            c.min.is_some(),
            c.all_bits.is_some(),
        ];
        if given.iter().filter(|&&g| g).count() != 1 {
            return Err(GazeError::Profile {
                path: self.profile.source.clone(),
                line: field.line,
                message: format!(
                    "valid on `{}` takes exactly one of equals, true, min, all_bits",
                    c.column
                ),
            });
        }
        let kind = if let Some(eq) = &c.equals {
            let mut nums = Vec::new();
            let mut texts = Vec::new();
            for v in eq {
                match v {
                    toml::Value::Integer(i) => nums.push(*i as f64),
                    toml::Value::Float(f) => nums.push(*f),
                    toml::Value::String(s) => texts.push(s.trim().to_string()),
                    toml::Value::Boolean(b) => texts.push(b.to_string()),
                    other => {
                        return Err(GazeError::Profile {
                            path: self.profile.source.clone(),
                            line: field.line,
                            message: format!(
                                "equals = [...] holds numbers or strings, not {other}"
                            ),
                        })
                    }
                }
            }
            TestKind::Equals(nums, texts)
        } else if let Some(t) = &c.truthy {
            TestKind::Truthy(t.iter().map(|s| s.trim().to_string()).collect())
        } else if let Some(m) = c.min {
            TestKind::Min(m)
        } else {
            TestKind::AllBits(c.all_bits.unwrap_or(0))
        };
        Ok(Test { field, kind })
    }

    // === Read a row
    /// The text of field `f`, or `Short` when the row ends before it.
    pub fn text<'r>(&self, rec: &'r csv::ByteRecord, f: Field) -> Result<&'r [u8], Miss> {
        rec.get(f.index).ok_or(Miss::Short)
    }

    pub fn number(&self, rec: &csv::ByteRecord, line: u64, f: Field) -> Result<f64, Miss> {
        let t = self.text(rec, f)?;
        parse_number(t, self.decimal_comma).ok_or_else(|| {
            Miss::Bad(self.mismatch(
                line,
                f,
                format!("`{}` is not a number", String::from_utf8_lossy(t)),
            ))
        })
    }

    pub fn vec4(&self, rec: &csv::ByteRecord, line: u64, src: &VecSrc) -> Result<[f64; 4], Miss> {
        let mut out = [0.0; 4];
        match src {
            VecSrc::Split(fields) => {
                for (o, &f) in out.iter_mut().zip(fields) {
                    *o = self.number(rec, line, f)?;
                }
            }
            VecSrc::Packed(f, n) => {
                let t = self.text(rec, *f)?;
                let owned;
                let t = if self.decimal_comma {
                    owned = String::from_utf8_lossy(t).replace(',', ".");
                    owned.as_bytes()
                } else {
                    t
                };
                if !parse_packed(t, *n, &mut out) {
                    return Err(Miss::Bad(self.mismatch(
                        line,
                        *f,
                        format!(
                            "`{}` is not {n} numbers packed in one field",
                            String::from_utf8_lossy(t)
                        ),
                    )));
                }
            }
        }
        Ok(out)
    }

    pub fn vec3(&self, rec: &csv::ByteRecord, line: u64, src: &VecSrc) -> Result<DVec3, Miss> {
        let v = self.vec4(rec, line, src)?;
        Ok(DVec3::new(v[0], v[1], v[2]))
    }

    /// A quaternion in x, y, z, w order; not unit length (beyond 1e-3) is an error with the row.
    pub fn quat(&self, rec: &csv::ByteRecord, line: u64, src: &VecSrc) -> Result<DQuat, Miss> {
        let q = DQuat::from_array(self.vec4(rec, line, src)?);
        match check_unit(q) {
            QuatCheck::NotUnit(n) => Err(Miss::Bad(self.mismatch(
                line,
                src.first(),
                format!("the quaternion ({}, {}, {}, {}) has length {n:.6}, not 1: check the columns and their x, y, z, w order", q.x, q.y, q.z, q.w),
            ))),
            _ => Ok(q),
        }
    }

    pub fn rotate(&self, rec: &csv::ByteRecord, line: u64, r: &RotSrc) -> Result<DQuat, Miss> {
        match r {
            RotSrc::Quaternion(src) => self.quat(rec, line, src),
            RotSrc::DeriveW(src) => derive_w(self.vec3(rec, line, src)?).map_err(|n| {
                Miss::Bad(self.mismatch(
                    line,
                    src.first(),
                    format!("w = \"derive\": the triplet has length {n:.6} > 1, so it is not the x, y, z of a unit quaternion"),
                ))
            }),
            RotSrc::Euler { src, order, degrees } => {
                let a = self.vec3(rec, line, src)?;
                let a = if *degrees {
                    DVec3::new(a.x.to_radians(), a.y.to_radians(), a.z.to_radians())
                } else {
                    a
                };
                Ok(order.quat(a))
            }
        }
    }

    /// The first failed test's reason, or `None` when all pass.
    pub fn failed(
        &self,
        rec: &csv::ByteRecord,
        line: u64,
        tests: &[Test],
    ) -> Result<Option<String>, Miss> {
        for t in tests {
            let raw = self.text(rec, t.field)?;
            let text = String::from_utf8_lossy(raw);
            let text = text.trim();
            let name = &self.headers[t.field.index];
            let ok = match &t.kind {
                TestKind::Equals(nums, texts) => {
                    texts.iter().any(|s| s == text)
                        || parse_number(raw, self.decimal_comma).is_some_and(|v| nums.contains(&v))
                }
                TestKind::Truthy(words) => words.iter().any(|w| w == text),
                TestKind::Min(m) => {
                    let v = self.number(rec, line, t.field)?;
                    if v >= *m {
                        continue;
                    }
                    return Ok(Some(format!("`{name}` below {m}")));
                }
                TestKind::AllBits(bits) => {
                    let v = self.number(rec, line, t.field)?;
                    v.is_finite() && v >= 0.0 && v.fract() == 0.0 && (v as u64) & bits == *bits
                }
            };
            if !ok {
                let shown = if text.is_empty() { "empty" } else { text };
                return Ok(Some(format!("`{name}` = {shown}")));
            }
        }
        Ok(None)
    }
}

/// The first header names, for "no such column" messages.
fn preview(headers: &[String]) -> String {
    let shown: Vec<&str> = headers.iter().take(12).map(String::as_str).collect();
    let more = headers.len().saturating_sub(shown.len());
    if more > 0 {
        format!("{}, ... {more} more", shown.join(", "))
    } else {
        shown.join(", ")
    }
}

//! A profile read from its TOML text: syntax and unknown keys located by line, then the rules
//! the document's types cannot state (one direction per ray, a frame somewhere, ...).

use std::path::Path;

use super::rotation::{signed_axis, EulerOrder};
use super::spec::{
    Columns, Combine, Conditions, DirectionSpec, GazeSpace, HeadSource, ProfileSpec, RaySpec,
    RotationSpec,
};
use crate::GazeError;

/// A parsed profile and the text it came from (for line numbers in errors).
#[derive(Debug, Clone)]
pub struct Profile {
    /// The built-in name, or the file stem.
    pub name: String,
    /// Where it came from, as errors name it: a path or `built-in profile NAME`.
    pub source: String,
    pub text: String,
    pub spec: ProfileSpec,
}

impl Profile {
    /// Reads a profile file.
    pub fn load(path: &Path) -> Result<Profile, GazeError> {
        let text = std::fs::read_to_string(path).map_err(|source| GazeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let name = path
            .file_stem()
            .map_or_else(|| "profile".into(), |s| s.to_string_lossy().into_owned());
        Profile::parse(&name, &path.display().to_string(), text)
    }

    /// Parses and checks a profile's text; `source` names it in errors.
    pub fn parse(name: &str, source: &str, text: String) -> Result<Profile, GazeError> {
        let spec: ProfileSpec = toml::from_str(&text).map_err(|e| {
            let line = e.span().map_or(0, |s| {
                text.as_bytes()[..s.start.min(text.len())]
                    .iter()
                    .filter(|&&b| b == b'\n')
                    .count()
                    + 1
            });
            GazeError::Profile {
                path: source.to_string(),
                line,
                message: explain(e.message().trim()),
            }
        })?;
        let profile = Profile {
            name: name.to_string(),
            source: source.to_string(),
            text,
            spec,
        };
        profile.validate()?;
        Ok(profile)
    }

    /// The 1-based line of the first `key =` in the text (0 when the key is implied).
    pub fn line_of(&self, key: &str) -> usize {
        self.text
            .lines()
            .position(|l| {
                let l = l.trim_start();
                l.strip_prefix(key)
                    .is_some_and(|rest| rest.trim_start().starts_with('='))
                    || l.contains(&format!("{key} ="))
                    || l.contains(&format!("\"{key}\""))
            })
            .map_or(0, |i| i + 1)
    }

    /// The 1-based line of a `[section]` header (0 when absent).
    pub fn line_of_section(&self, section: &str) -> usize {
        let header = format!("[{section}]");
        self.text
            .lines()
            .position(|l| l.trim() == header)
            .map_or(0, |i| i + 1)
    }

    /// An error at the line of `key` (or of `section` when the key is absent).
    pub fn error(&self, key: &str, section: &str, message: impl Into<String>) -> GazeError {
        let line = match self.line_of(key) {
            0 => self.line_of_section(section),
            l => l,
        };
        GazeError::Profile {
            path: self.source.clone(),
            line,
            message: message.into(),
        }
    }

    /// Every column the profile names (for header detection among built-ins).
    pub fn columns(&self) -> Vec<String> {
        let s = &self.spec;
        let mut out: Vec<String> = Vec::new();
        let conditions = |c: &Option<Conditions>| -> Vec<String> {
            c.iter()
                .flat_map(Conditions::list)
                .map(|c| c.column.clone())
                .collect()
        };
        out.extend(s.time.as_ref().map(|t| t.column.clone()));
        for n in [&s.subject, &s.stimulus].into_iter().flatten() {
            out.extend(n.column.clone());
        }
        if let Some(h) = &s.head {
            out.extend(h.position.iter().flat_map(Columns::names).cloned());
            out.extend(
                match &h.rotation {
                    Some(RotationSpec::Quaternion(q)) => q.quaternion.names(),
                    Some(RotationSpec::Euler(e)) => e.euler.names(),
                    None => &[],
                }
                .iter()
                .cloned(),
            );
            out.extend(conditions(&h.valid));
        }
        for ray in self.rays() {
            for c in [&ray.origin, &ray.point].into_iter().flatten() {
                out.extend(c.names().iter().cloned());
            }
            out.extend(
                match &ray.direction {
                    Some(DirectionSpec::Vector(v)) => v.names(),
                    Some(DirectionSpec::Rotation(r)) => r.quaternion.names(),
                    None => &[],
                }
                .iter()
                .cloned(),
            );
            out.extend(conditions(&ray.valid));
        }
        out.sort();
        out.dedup();
        out
    }

    /// `[gaze]` itself and its per-eye tables.
    fn rays(&self) -> Vec<RaySpec> {
        let g = &self.spec.gaze;
        let mut v = vec![g.ray()];
        v.extend(g.left.clone());
        v.extend(g.right.clone());
        v
    }

    // === The rules serde cannot state
    fn validate(&self) -> Result<(), GazeError> {
        let s = &self.spec;
        let g = &s.gaze;
        if s.xdf.is_none() && s.time.is_none() {
            return Err(self.error(
                "time",
                "time",
                "a delimited log needs [time] column and unit",
            ));
        }
        if let Some(t) = &s.time {
            if t.unit == super::spec::TimeUnit::Datetime && t.format.is_none() {
                return Err(self.error(
                    "unit",
                    "time",
                    "[time] unit = \"datetime\" needs format, e.g. \"%m/%d/%Y %H:%M:%S%.f\"",
                ));
            }
        }
        for (key, n) in [("subject", &s.subject), ("stimulus", &s.stimulus)] {
            if let Some(n) = n {
                if n.column.is_some() == n.value.is_some() {
                    return Err(self.error(
                        key,
                        key,
                        format!("[{key}] takes one of column = \"...\" or value = \"...\""),
                    ));
                }
            }
        }
        if let Some(h) = &s.head {
            match h.from {
                HeadSource::Columns if h.rotation.is_none() => {
                    return Err(self.error(
                        "rotation",
                        "head",
                        "[head] needs rotation (or from = \"pose-log\" for a pose from --pose)",
                    ))
                }
                HeadSource::PoseLog if h.position.is_some() || h.rotation.is_some() => {
                    return Err(self.error(
                        "from",
                        "head",
                        "[head] from = \"pose-log\" takes its pose from --pose: drop position and rotation",
                    ))
                }
                _ => {}
            }
            if let Some(j) = &h.join {
                if j != "interpolate" && j != "nearest" {
                    return Err(self.error(
                        "join",
                        "head",
                        format!("[head] join = {j:?}: use \"interpolate\" or \"nearest\""),
                    ));
                }
            }
            if let Some(RotationSpec::Euler(e)) = &h.rotation {
                if EulerOrder::parse(&e.order).is_none() {
                    return Err(self.error(
                        "order",
                        "head",
                        format!(
                            "order = {:?}: three distinct axes, one of {}",
                            e.order,
                            EulerOrder::ALL.join(", ")
                        ),
                    ));
                }
                if e.unit != "deg" && e.unit != "rad" {
                    return Err(self.error(
                        "unit",
                        "head",
                        format!("Euler unit = {:?}: \"deg\" or \"rad\"", e.unit),
                    ));
                }
                self.arity(&e.euler, 3, "euler")?;
            }
            if let Some(RotationSpec::Quaternion(q)) = &h.rotation {
                let n = match q.w.as_deref() {
                    None => 4,
                    Some("derive") => 3,
                    Some(w) => {
                        return Err(self.error(
                            "w",
                            "head",
                            format!(
                                "w = {w:?}: the only value is \"derive\" (w dropped by the logger)"
                            ),
                        ))
                    }
                };
                self.arity(&q.quaternion, n, "quaternion")?;
            }
            if let Some(p) = &h.position {
                self.arity(p, 3, "position")?;
            }
        }
        let frame_known = g.frame.is_some() || s.head.is_some() || s.xdf.is_some();
        if !frame_known {
            return Err(self.error(
                "frame",
                "gaze",
                "[gaze] needs frame when there is no [head]: one of \"unity\", \"openxr\", \"unreal\", \"sranipal\" or { handedness, up, forward }",
            ));
        }
        if s.xdf.is_some() {
            return Ok(());
        }
        let eyes = g.left.is_some() || g.right.is_some();
        let own = g.direction.is_some() || g.point.is_some();
        if eyes && own {
            return Err(self.error(
                "direction",
                "gaze",
                "[gaze] has its own ray and [gaze.left]/[gaze.right]: give one or the other",
            ));
        }
        if !eyes && !own {
            return Err(self.error(
                "direction",
                "gaze",
                "[gaze] needs direction, point, or [gaze.left] and [gaze.right]",
            ));
        }
        if !eyes && g.combine.is_some() {
            return Err(self.error(
                "combine",
                "gaze",
                "combine needs [gaze.left] and [gaze.right]",
            ));
        }
        if s.head.is_none() && g.space == GazeSpace::Head {
            return Err(self.error("space", "gaze", "space = \"head\" needs a [head] pose (columns, or from = \"pose-log\"); rays already in the world are space = \"world\""));
        }
        if eyes && g.origin.is_some() {
            return Err(self.error(
                "origin",
                "gaze",
                "with [gaze.left]/[gaze.right] each eye gives its own origin: move origin there",
            ));
        }
        if g.one_eye.is_some() && !matches!(g.combine, None | Some(Combine::Cyclopean)) {
            return Err(self.error(
                "one_eye",
                "gaze",
                "one_eye applies to combine = \"cyclopean\" only",
            ));
        }
        if let Some(h) = &s.head {
            if h.from == HeadSource::PoseLog && h.valid.is_some() {
                return Err(self.error("valid", "head", "[head] valid tests this log's columns; with from = \"pose-log\" the pose log's own `valid` column is used"));
            }
        }
        if eyes {
            let missing = match g.combine {
                Some(Combine::Left) => g.left.is_none().then_some("left"),
                Some(Combine::Right) => g.right.is_none().then_some("right"),
                _ => None,
            };
            if let Some(side) = missing {
                return Err(self.error(
                    "combine",
                    "gaze",
                    format!("combine = \"{side}\" needs [gaze.{side}]"),
                ));
            }
            let need_both = !matches!(g.combine, Some(Combine::Left | Combine::Right));
            let need = |side: &Option<RaySpec>| side.is_some() || !need_both;
            if !need(&g.left) || !need(&g.right) {
                return Err(self.error(
                    "combine",
                    "gaze",
                    "combine = \"cyclopean\" or \"both\" needs both [gaze.left] and [gaze.right]",
                ));
            }
            for (side, r) in [("gaze.left", &g.left), ("gaze.right", &g.right)] {
                if let Some(r) = r {
                    self.check_ray(r, side)?;
                }
            }
        } else {
            self.check_ray(&g.ray(), "gaze")?;
        }
        let world_origin = s.head.is_some() || g.origin.is_some() || eyes;
        if g.space == GazeSpace::World && !world_origin {
            return Err(self.error(
                "origin",
                "gaze",
                "world-space gaze needs origin (or a [head] whose position is the origin)",
            ));
        }
        Ok(())
    }

    fn check_ray(&self, r: &RaySpec, section: &str) -> Result<(), GazeError> {
        match (&r.direction, &r.point) {
            (Some(_), Some(_)) => Err(self.error(
                "point",
                section,
                format!("[{section}] gives direction and point: one of them"),
            )),
            (None, None) => Err(self.error(
                "direction",
                section,
                format!("[{section}] needs direction or point"),
            )),
            (Some(DirectionSpec::Rotation(q)), None) => {
                if signed_axis(&q.forward).is_none() {
                    return Err(self.error(
                        "forward",
                        section,
                        format!("forward = {:?}: a signed axis such as \"+z\"", q.forward),
                    ));
                }
                self.arity(&q.quaternion, 4, "quaternion")
            }
            (Some(DirectionSpec::Vector(v)), None) => self.arity(v, 3, "direction"),
            (None, Some(p)) => self.arity(p, 3, "point"),
        }
        .and_then(|_| match &r.origin {
            Some(o) => self.arity(o, 3, "origin"),
            None => Ok(()),
        })
    }

    fn arity(&self, c: &Columns, n: usize, key: &str) -> Result<(), GazeError> {
        match c {
            Columns::Split(v) if v.len() != n => Err(self.error(
                key,
                "",
                format!(
                    "{key} lists {} columns; it takes {n} (or one packed column)",
                    v.len()
                ),
            )),
            _ => Ok(()),
        }
    }
}

/// serde's message for an inline table of none of a key's forms, said with the forms.
fn explain(message: &str) -> String {
    let forms = [
        ("RotationSpec", "rotation = { quaternion = [x, y, z, w columns] }, { quaternion = [x, y, z], w = \"derive\" } or { euler = [3 columns], order = \"ZXY\", unit = \"deg\" }"),
        ("DirectionSpec", "direction = [3 columns], \"one packed column\" or { quaternion = [4 columns], forward = \"+z\" }"),
        ("Conditions", "valid = { column = \"...\", equals = [...] | true = [...] | min = 0.6 | all_bits = 3 } or a list of them"),
        ("Columns", "[x, y, z] column names or one packed column name"),
    ];
    match forms
        .iter()
        .find(|(name, _)| message.contains(&format!("untagged enum {name}")))
    {
        Some((_, form)) => format!(
            "{message}: the forms are {form} (a misspelt key inside the braces also gives this)"
        ),
        None => message.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        Profile::parse("t", "p.toml", text.to_string())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    }

    const OK: &str = "[time]\ncolumn = \"t\"\nunit = \"s\"\n[gaze]\nspace = \"world\"\nframe = \"unity\"\norigin = [\"ox\", \"oy\", \"oz\"]\ndirection = \"dir\"\n";

    #[test]
    fn a_valid_profile_lists_its_columns() {
        let p = Profile::parse("t", "p.toml", OK.into()).unwrap();
        assert_eq!(p.columns(), ["dir", "ox", "oy", "oz", "t"]);
        assert_eq!(p.line_of("direction"), 8);
    }

    #[test]
    fn errors_name_the_profile_line() {
        let e = err(&OK.replace("space", "spaec"));
        assert!(
            e.starts_with("p.toml: line 5:") && e.contains("spaec"),
            "{e}"
        );
        let e = err(&OK.replace("direction = \"dir\"\n", ""));
        assert!(e.contains("line 4") && e.contains("needs direction"), "{e}");
        let e = err(&OK.replace("frame = \"unity\"\n", ""));
        assert!(e.contains("line 4") && e.contains("needs frame"), "{e}");
        let e = err(&OK.replace("\"oz\"]", "\"oz\", \"ow\"]"));
        assert!(e.contains("line 7") && e.contains("takes 3"), "{e}");
        let e = err(&format!("{OK}[head]\nframe = \"unity\"\nrotation = {{ euler = [\"a\", \"b\", \"c\"], order = \"ZZY\", unit = \"deg\" }}\n"));
        assert!(
            e.contains("line 11") && e.contains("three distinct axes"),
            "{e}"
        );
        let e = err(&OK.replace(
            "direction = \"dir\"",
            "direction = { quat = [\"a\", \"b\", \"c\", \"d\"], forward = \"+z\" }",
        ));
        assert!(
            e.contains("line 8") && e.contains("forward = \"+z\" }"),
            "{e}"
        );
        let e = err("[time]\ncolumn = \"t\"\nunit = \"minutes\"\n");
        assert!(e.contains("line 3"), "{e}");
    }
}

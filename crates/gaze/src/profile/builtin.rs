//! The built-in profiles (the TOML files in `crates/gaze/profiles/`), and the choice of one by
//! a log's header when the user names none.

use std::path::Path;

use super::load::Profile;
use crate::GazeError;

/// Every built-in profile: name and TOML text.
pub const BUILTINS: [(&str, &str); 6] = [
    (
        "eyedentify3d-vive",
        include_str!("../../profiles/eyedentify3d-vive.toml"),
    ),
    (
        "eyedentify3d-pico",
        include_str!("../../profiles/eyedentify3d-pico.toml"),
    ),
    ("varjo-base", include_str!("../../profiles/varjo-base.toml")),
    (
        "pupil-player",
        include_str!("../../profiles/pupil-player.toml"),
    ),
    (
        "tobii-pro-unity",
        include_str!("../../profiles/tobii-pro-unity.toml"),
    ),
    ("varjo", include_str!("../../profiles/varjo.toml")),
];

/// The built-in profile `name`, or an error listing them.
pub fn builtin(name: &str) -> Result<Profile, GazeError> {
    let (n, text) =
        BUILTINS
            .iter()
            .find(|(n, _)| *n == name)
            .ok_or_else(|| GazeError::Profile {
                path: name.to_string(),
                line: 0,
                message: format!(
                    "no built-in profile {name:?}; built in: {}",
                    names().join(", ")
                ),
            })?;
    Profile::parse(n, &format!("built-in profile {n}"), text.to_string())
}

/// The built-in names.
pub fn names() -> Vec<&'static str> {
    BUILTINS.iter().map(|(n, _)| *n).collect()
}

/// Every built-in profile, parsed.
pub fn all() -> Result<Vec<Profile>, GazeError> {
    names().into_iter().map(builtin).collect()
}

/// A profile file, or a built-in name when no such file exists.
pub fn resolve(name_or_path: &str) -> Result<Profile, GazeError> {
    let path = Path::new(name_or_path);
    if path.exists() || name_or_path.ends_with(".toml") {
        Profile::load(path)
    } else {
        builtin(name_or_path)
    }
}

/// The built-in profiles whose columns are all in a log's `headers` (header detection).
pub fn matching(headers: &[String]) -> Result<Vec<Profile>, GazeError> {
    Ok(all()?
        .into_iter()
        .filter(|p| p.columns().iter().all(|c| headers.contains(c)))
        .collect())
}

/// The error for a header that no built-in profile fits: each one with how many of its
/// columns the header lacks.
pub fn no_match(path: &Path, headers: &[String]) -> GazeError {
    let profiles = match all() {
        Ok(p) => p,
        Err(e) => return e,
    };
    let near: Vec<String> = profiles
        .iter()
        .map(|p| {
            let cols = p.columns();
            let missing: Vec<&String> = cols.iter().filter(|c| !headers.contains(c)).collect();
            format!(
                "{} (missing {} of {} columns, e.g. `{}`)",
                p.name,
                missing.len(),
                cols.len(),
                missing.first().map_or("", |c| c.as_str())
            )
        })
        .collect();
    GazeError::Csv {
        path: path.to_path_buf(),
        line: 1,
        message: format!(
            "no built-in profile matches this header; candidates: {}. Write a profile (meshgaze inspect {} --out draft.toml) or name a format with --from",
            near.join("; "),
            path.display()
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses_and_names_its_columns() {
        for p in all().unwrap() {
            assert!(!p.columns().is_empty(), "{}", p.name);
            assert!(p.spec.description.is_some(), "{}", p.name);
        }
        assert!(builtin("nope")
            .unwrap_err()
            .to_string()
            .contains("varjo-base"));
    }

    #[test]
    fn detection_picks_the_one_matching_header() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("g.csv");
        std::fs::write(&p, "gaze_timestamp,confidence,gaze_point_3d_x,gaze_point_3d_y,gaze_point_3d_z\n1,1,0,0,1\n").unwrap();
        let headers: Vec<String> = [
            "gaze_timestamp",
            "confidence",
            "gaze_point_3d_x",
            "gaze_point_3d_y",
            "gaze_point_3d_z",
        ]
        .map(String::from)
        .to_vec();
        let fits = matching(&headers).unwrap();
        assert_eq!(
            fits.iter().map(|p| p.name.as_str()).collect::<Vec<_>>(),
            ["pupil-player"]
        );
        let (_, label) = crate::formats::LogSource::Detect.resolve(&p).unwrap();
        assert_eq!(label, "--profile pupil-player (detected from the header)");
        std::fs::write(&p, "a,b\n1,2\n").unwrap();
        assert!(matching(&["a".into(), "b".into()]).unwrap().is_empty());
        let e = crate::formats::LogSource::Detect
            .resolve(&p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no built-in profile") && e.contains("varjo-base (missing"),
            "{e}"
        );
    }
}

//! The built-in profiles (the TOML files in `crates/gaze/profiles/`), and the choice of one by
//! a log's header when the user names none.

use std::path::Path;

use super::load::Profile;
use super::spec::TableSpec;
use super::table::LogReader;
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

/// The one built-in profile whose columns are all in the log's header; none or several is an
/// error listing the candidates.
pub fn detect(path: &Path) -> Result<Profile, GazeError> {
    let headers = LogReader::open(path, &TableSpec::default())?.headers;
    let profiles = all()?;
    let fits: Vec<&Profile> = profiles
        .iter()
        .filter(|p| p.columns().iter().all(|c| headers.contains(c)))
        .collect();
    match fits.as_slice() {
        [one] => Ok((*one).clone()),
        [] => {
            let near: Vec<String> = profiles
                .iter()
                .map(|p| {
                    let cols = p.columns();
                    let missing: Vec<&String> =
                        cols.iter().filter(|c| !headers.contains(c)).collect();
                    format!(
                        "{} (missing {} of {} columns, e.g. `{}`)",
                        p.name,
                        missing.len(),
                        cols.len(),
                        missing.first().map_or("", |c| c.as_str())
                    )
                })
                .collect();
            Err(GazeError::Csv {
                path: path.to_path_buf(),
                line: 1,
                message: format!(
                    "no built-in profile matches this header; candidates: {}. Write a profile (meshgaze inspect {} --out draft.toml) or name a format with --from",
                    near.join("; "),
                    path.display()
                ),
            })
        }
        many => Err(GazeError::Csv {
            path: path.to_path_buf(),
            line: 1,
            message: format!(
                "several built-in profiles match this header: {}; choose one with --profile",
                many.iter()
                    .map(|p| p.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        }),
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
        assert_eq!(detect(&p).unwrap().name, "pupil-player");
        std::fs::write(&p, "a,b\n1,2\n").unwrap();
        let e = detect(&p).unwrap_err().to_string();
        assert!(
            e.contains("no built-in profile") && e.contains("varjo-base (missing"),
            "{e}"
        );
    }
}

//! How a log is read, the one composition every reader calls (`convert`, `--gaze-format` /
//! `--gaze-profile`, batch manifests, Python): a named format, a profile, or the one built-in
//! profile or format its header matches; then the self-check, which `strict` turns into an
//! error.

use std::path::Path;

use super::check::SelfCheck;
use super::{convert, ConvertOptions, Converted, Format};
use crate::profile::{self, Profile};
use crate::GazeError;

/// How to read a log.
#[derive(Debug, Clone)]
pub enum LogSource {
    /// A format adapter (`--from`, `--gaze-format`).
    Format(Format),
    /// A profile (`--profile`, `--gaze-profile`).
    Profile(Box<Profile>),
    /// The built-in profile or format whose columns the header holds.
    Detect,
}

impl LogSource {
    /// From the command-line choices: `--from`/`--gaze-format` and `--profile`/`--gaze-profile`
    /// (a file, or a built-in name); both is an error, neither detects.
    pub fn choose(format: Option<Format>, profile: Option<&str>) -> Result<LogSource, GazeError> {
        match (format, profile) {
            (Some(f), Some(p)) => Err(GazeError::Profile {
                path: p.to_string(),
                line: 0,
                message: format!("give a format ({f}) or a profile, not both"),
            }),
            (Some(f), None) => Ok(LogSource::Format(f)),
            (None, Some(p)) => Ok(LogSource::Profile(Box::new(profile::builtin::resolve(p)?))),
            (None, None) => Ok(LogSource::Detect),
        }
    }

    /// The concrete reader for `path`: detection looks at the header (or XDF's magic).
    pub fn resolve(&self, path: &Path) -> Result<(LogSource, String), GazeError> {
        match self {
            LogSource::Format(f) => Ok((self.clone(), format!("--from {f}"))),
            LogSource::Profile(p) => Ok((self.clone(), format!("--profile {}", p.name))),
            LogSource::Detect => detect(path),
        }
    }

    /// Reads `path` and checks what it read.
    pub fn read(
        &self,
        path: &Path,
        o: &ConvertOptions,
    ) -> Result<(Converted, SelfCheck), GazeError> {
        let (source, label) = self.resolve(path)?;
        let converted = match &source {
            LogSource::Format(f) => convert(*f, path, o)?,
            LogSource::Profile(p) => profile::read(p, path, o)?,
            LogSource::Detect => unreachable!("resolve never returns Detect"),
        };
        let check = SelfCheck::of(&converted, &label);
        Ok((converted, check))
    }

    /// [`LogSource::read`], with the self-check's warnings an error under `strict`.
    pub fn read_checked(
        &self,
        path: &Path,
        o: &ConvertOptions,
        strict: bool,
    ) -> Result<(Converted, SelfCheck), GazeError> {
        let (converted, check) = self.read(path, o)?;
        if strict {
            check.strict(path)?;
        }
        Ok((converted, check))
    }
}

/// The one built-in profile or format adapter whose columns the header holds.
fn detect(path: &Path) -> Result<(LogSource, String), GazeError> {
    if is_xdf(path) {
        return Ok((
            LogSource::Format(Format::Xdf),
            "--from xdf (an XDF file)".into(),
        ));
    }
    let headers = profile::table::LogReader::open(path, &Default::default())?.headers;
    let profiles = profile::builtin::matching(&headers)?;
    // Built-in profiles first: the format adapters' columns overlap some of theirs (a Pupil
    // Player export is also what `--from pupil` reads).
    match profiles.as_slice() {
        [one] => Ok((
            LogSource::Profile(Box::new(one.clone())),
            format!("--profile {} (detected from the header)", one.name),
        )),
        [] => match Format::detect(&headers) {
            Some(f) => Ok((
                LogSource::Format(f),
                format!("--from {f} (detected from the header)"),
            )),
            None => Err(profile::builtin::no_match(path, &headers)),
        },
        many => {
            let names: Vec<String> = many
                .iter()
                .map(|p| format!("--profile {}", p.name))
                .collect();
            Err(GazeError::Csv {
                path: path.to_path_buf(),
                line: 1,
                message: format!(
                    "the header matches several built-in profiles: {}; choose one",
                    names.join(", ")
                ),
            })
        }
    }
}

/// Whether the file starts with XDF's magic.
pub(crate) fn is_xdf(path: &Path) -> bool {
    use std::io::Read;
    let mut magic = [0u8; 4];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok()
        && &magic == super::xdf::MAGIC
}

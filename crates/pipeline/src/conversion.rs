//! Headset logs to one canonical CSV (`meshgaze convert`): every log read and self-checked
//! before anything is written, their frames checked to agree, the CSV with a comment naming
//! the frame to declare in the scene, and the self-checks beside it as `OUT.check.json`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use meshgaze_export::write_atomic;
use meshgaze_gaze::formats::check::SelfCheck;
use meshgaze_gaze::formats::{ConvertOptions, Converted, LogSource};

/// The logs read into one recording, with each log's self-check.
pub struct Conversion {
    pub converted: Converted,
    pub checks: Vec<(PathBuf, SelfCheck)>,
}

/// Reads every log of `logs` with `source` (with `strict`, a self-check warning is an error),
/// calling `checked` with each log's self-check as it is read. The logs' frames must agree.
pub fn convert_logs(
    source: &LogSource,
    logs: &[PathBuf],
    options: &ConvertOptions,
    strict: bool,
    checked: &mut dyn FnMut(&Path, &SelfCheck),
) -> Result<Conversion> {
    let mut converted: Option<Converted> = None;
    let mut checks: Vec<(PathBuf, SelfCheck)> = Vec::new();
    for log in logs {
        let (next, check) = source.read_checked(log, options, strict)?;
        checked(log, &check);
        match &mut converted {
            None => converted = Some(next),
            Some(c) => {
                if next.handedness != c.handedness {
                    bail!(
                        "{}: its rays are in another frame than {}'s; convert them separately",
                        log.display(),
                        logs[0].display()
                    );
                }
                c.recording.append(next.recording);
            }
        }
        checks.push((log.clone(), check));
    }
    let converted = converted.context("--in needs a log")?;
    Ok(Conversion { converted, checks })
}

impl Conversion {
    /// Writes the canonical CSV to `out` and the self-checks to `OUT.check.json`, each
    /// atomically; returns the path of the latter.
    pub fn write(&self, out: &Path) -> Result<PathBuf> {
        let mut text = Vec::new();
        if let Some(h) = self.converted.handedness {
            use std::io::Write;
            writeln!(
                text,
                "# meshgaze convert {}: {} frame, metres; use handedness = {} and units = \"m\" in the scene",
                self.checks[0].1.source.split(" (").next().unwrap_or_default(),
                h.name(),
                toml_frame(h)
            )?;
        }
        self.converted.recording.write_csv(&mut text)?;
        let report = serde_json::json!({
            "logs": self.checks
                .iter()
                .map(|(log, check)| serde_json::json!({ "log": log, "check": check }))
                .collect::<Vec<_>>(),
        });
        let check_path = PathBuf::from(format!("{}.check.json", out.display()));
        write_atomic(
            &check_path,
            serde_json::to_string_pretty(&report)?.as_bytes(),
        )?;
        write_atomic(out, &text)?;
        Ok(check_path)
    }
}

/// A frame as a scene file's `handedness` value: a preset name, or its inline table.
fn toml_frame(f: meshgaze_gaze::Frame) -> String {
    match f.preset_name() {
        Some(n) => format!("\"{n}\""),
        None => f.name(),
    }
}

//! Writes a canonical head-form recording as one XDF file per subject (a gaze stream and a head
//! pose stream, `double64`), for `scripts/bench.sh` to time `--from xdf`.
//! Usage: `xdf_session RECORDING.csv OUT_DIR`.

#[path = "../tests/common/xdf_writer.rs"]
mod xdf_writer;

use std::path::PathBuf;

use meshgaze_gaze::Recording;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(input), Some(out)) = (args.get(1), args.get(2)) else {
        return Err("usage: xdf_session RECORDING.csv OUT_DIR".into());
    };
    let recording = Recording::load(&PathBuf::from(input))?;
    let out = PathBuf::from(out);
    std::fs::create_dir_all(&out)?;
    let rows = xdf_writer::head_rows(&recording).ok_or("the recording is not in head form")?;
    for (name, rows) in recording.subjects.iter().zip(rows) {
        std::fs::write(
            out.join(format!("{name}.xdf")),
            xdf_writer::head_form_xdf(&rows, 90.0),
        )?;
    }
    Ok(())
}

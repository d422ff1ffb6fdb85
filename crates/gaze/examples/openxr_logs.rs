//! Writes a canonical recording as one OpenXR eye gaze log per subject (world space, `time_ns`,
//! gaze pose with the gaze along its -z axis), for `scripts/bench.sh` to time the adapters.
//! Usage: `openxr_logs RECORDING.csv OUT_DIR`.

use std::fmt::Write as _;
use std::path::PathBuf;

use glam::{DQuat, DVec3};
use meshgaze_gaze::Recording;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let (Some(input), Some(out)) = (args.get(1), args.get(2)) else {
        return Err("usage: openxr_logs RECORDING.csv OUT_DIR".into());
    };
    let recording = Recording::load(&PathBuf::from(input))?;
    let out = PathBuf::from(out);
    std::fs::create_dir_all(&out)?;
    let mut logs = vec![
        String::from("time_ns,gaze_position,gaze_orientation,is_valid\n");
        recording.subjects.len()
    ];
    for s in &recording.samples {
        let (o, q) = match s.gaze.world_ray() {
            Some(r) => (
                r.origin,
                DQuat::from_rotation_arc(DVec3::NEG_Z, r.direction),
            ),
            None => (
                DVec3::NAN,
                DQuat::from_xyzw(f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            ),
        };
        writeln!(
            logs[s.subject as usize],
            "{},\"({}, {}, {})\",\"({}, {}, {}, {})\",{}",
            s.t * 1e9,
            o.x,
            o.y,
            o.z,
            q.x,
            q.y,
            q.z,
            q.w,
            s.valid as u8
        )?;
    }
    for (name, log) in recording.subjects.iter().zip(logs) {
        std::fs::write(out.join(format!("{name}.csv")), log)?;
    }
    Ok(())
}

//! Converting a 300 MB log: a Varjo XR plugin log read by the `varjo` format adapter and by
//! its built-in profile (the same bytes out), and a 42-column SRanipal lab log read by the
//! `eyedentify3d-vive` profile. Each case runs in a child process of its own, alternating, so
//! that its peak memory (VmHWM) is its own.
//!
//! `cargo bench -p meshgaze-gaze --bench convert [-- MB]` (default 300)

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use meshgaze_gaze::formats::{ConvertOptions, Format, LogSource};
use meshgaze_gaze::profile::builtin;

/// Writes a Varjo XR plugin log of about `mb` MB.
fn varjo_log(path: &Path, mb: usize) -> usize {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(f, "Frame;CaptureTime;LogTime;HMDPosition;HMDRotation;GazeStatus;CombinedGazeForward;CombinedGazePosition").unwrap();
    let (mut bytes, mut n) = (0usize, 0usize);
    while bytes < mb << 20 {
        let a = n as f64 * 1e-3;
        let (s, c) = (a.sin() * 0.3, (a * 0.7).cos() * 0.2);
        let q = glam::DQuat::from_rotation_y(s);
        let line = format!(
            "{n};{};{:.4};({:.4}, 1.6012, {:.4});({:.5}, {:.5}, {:.5}, {:.5});VALID;({:.5}, {:.5}, {:.5});(0.0310, 0.0000, 0.0000)\n",
            2_000_000_000u64 + n as u64 * 11_111_111,
            a,
            c,
            s,
            q.x, q.y, q.z, q.w,
            s * 0.5, c * 0.5, (1.0 - (s * s + c * c) * 0.25).sqrt()
        );
        bytes += line.len();
        f.write_all(line.as_bytes()).unwrap();
        n += 1;
    }
    n
}

/// Writes a 42-column SRanipal lab log (the EyeDentify3d layout) of about `mb` MB.
fn sranipal_log(path: &Path, mb: usize) -> usize {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    writeln!(f, "time(100ns);time_stamp(ms);time(UnityVideoPlayer);frame;eye_valid_L;eye_valid_R;openness_L;openness_R;pupil_diameter_L(mm);pupil_diameter_R(mm);pos_sensor_L.x;pos_sensor_L.y;pos_sensor_R.x;pos_sensor_R.y;gaze_origin_L.x(mm);gaze_origin_L.y(mm);gaze_origin_L.z(mm);gaze_origin_R.x(mm);gaze_origin_R.y(mm);gaze_origin_R.z(mm);gaze_direct_L.x;gaze_direct_L.y;gaze_direct_L.z;gaze_direct_R.x;gaze_direct_R.y;gaze_direct_R.z;gaze_sensitive;frown_L;frown_R;squeeze_L;squeeze_R;wide_L;wide_R;distance_valid_C;distance_C(mm);track_imp_cnt;helmet_pos_x;helmet_pos_y;helmet_pos_z;helmet_rot_x;helmet_rot_y;helmet_rot_z").unwrap();
    let (mut bytes, mut n) = (0usize, 0usize);
    while bytes < mb << 20 {
        let a = n as f64 * 1e-3;
        let (s, c) = (a.sin() * 0.1, a.cos() * 0.1);
        let z = (1.0 - s * s - c * c).sqrt();
        let line = format!(
            "{};{};0.00;{};31;31;1;1;3.838287;3.95491;0.4016598;0.6512723;0.4506908;0.6218395;38.03552;1.21048;-37.88521;-32.1974;1.92186;-37.52078;{s:.7};{c:.7};{z:.7};{s:.7};{c:.7};{z:.7};0.007;0;0;0;0;0.8889974;0.8889974;False;0;0;0.7961;1.2287;0.7097;{:.4};{:.4};359.7081\n",
            638_342_802_882_596_202u64 + n as u64 * 79_765,
            -1_511_527_596 + n as i64 * 8,
            123_311 + n,
            (a * 3.0).sin() * 10.0 + 360.0 * f64::from(u8::from(a.sin() < 0.0)),
            (a * 0.5).cos() * 40.0 + 320.0,
        );
        bytes += line.len();
        f.write_all(line.as_bytes()).unwrap();
        n += 1;
    }
    n
}

/// The peak resident memory of this process, MB.
fn peak_mb() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

/// One case in this (child) process: read, write the canonical CSV, report.
fn child(case: &str, path: &Path) {
    let source = match case {
        "varjo-adapter" => LogSource::Format(Format::Varjo),
        "varjo-profile" => LogSource::Profile(Box::new(builtin::builtin("varjo").unwrap())),
        _ => LogSource::Profile(Box::new(builtin::builtin("eyedentify3d-vive").unwrap())),
    };
    let start = Instant::now();
    let (c, check) = source.read(path, &ConvertOptions::default()).unwrap();
    let read_s = start.elapsed().as_secs_f64();
    let mut sink = std::io::BufWriter::with_capacity(1 << 20, std::io::sink());
    c.recording.write_csv(&mut sink).unwrap();
    let total_s = start.elapsed().as_secs_f64();
    println!(
        "{case:<15} {:>9} samples  read {read_s:6.2} s  read+write {total_s:6.2} s  peak {:7.0} MB  ({} usable)",
        c.recording.samples.len(),
        peak_mb(),
        check.usable
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let (Some(case), Some(path)) = (std::env::var_os("MG_CONVERT_CASE"), args.get(1)) {
        return child(&case.to_string_lossy(), Path::new(path));
    }
    let mb = args
        .iter()
        .skip(1)
        .find_map(|a| a.parse::<usize>().ok())
        .unwrap_or(300);
    let dir = tempfile::tempdir().unwrap();
    let varjo: PathBuf = dir.path().join("varjo.csv");
    let sranipal: PathBuf = dir.path().join("sranipal.csv");
    let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len()) as f64 / (1 << 20) as f64;
    let n = varjo_log(&varjo, mb);
    println!("varjo log: {n} rows, {:.0} MB", size(&varjo));
    let n = sranipal_log(&sranipal, mb);
    println!(
        "sranipal log: {n} rows, {:.0} MB, 42 columns",
        size(&sranipal)
    );
    let exe = std::env::current_exe().unwrap();
    for round in 1..=3 {
        println!("round {round}");
        for (case, path) in [
            ("varjo-adapter", &varjo),
            ("varjo-profile", &varjo),
            ("sranipal", &sranipal),
        ] {
            let status = Command::new(&exe)
                .arg(path)
                .env("MG_CONVERT_CASE", case)
                .status()
                .unwrap();
            assert!(status.success(), "{case}");
        }
    }
}

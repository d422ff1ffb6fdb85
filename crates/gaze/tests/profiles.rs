//! Log profiles end to end: a simulated head and gaze written through a profile in every frame
//! preset and rotation form reads back to the same world rays; the profiles of the format
//! adapters write the adapters' bytes; bad logs and profiles are located errors.

use std::fmt::Write as _;
use std::path::Path;

use glam::{DQuat, DVec3, EulerRot};
use meshgaze_gaze::formats::{convert, ConvertOptions, Format, LogSource};
use meshgaze_gaze::profile::{builtin, read, Profile};
use meshgaze_gaze::{Frame, GazeError, Recording};
use proptest::prelude::*;

/// Frames the proptest writes in: the presets and one custom frame.
fn frames() -> Vec<(String, Frame)> {
    let mut v: Vec<(String, Frame)> = ["unity", "openxr", "unreal", "sranipal"]
        .iter()
        .map(|n| (format!("\"{n}\""), Frame::preset(n).unwrap()))
        .collect();
    v.push((
        "{ handedness = \"left\", up = \"-y\", forward = \"+x\" }".into(),
        Frame::from_axes("left", "-y", "+x").unwrap(),
    ));
    v
}

/// How the head rotation is written.
#[derive(Debug, Clone, Copy)]
enum Form {
    /// x, y, z, w columns, stored in the file as w, z, x, y.
    Quaternion,
    /// x, y, z with w dropped.
    DeriveW,
    /// Euler degrees about x, y, z, applied in this order.
    Euler(&'static str),
}

const FORMS: [Form; 8] = [
    Form::Quaternion,
    Form::DeriveW,
    Form::Euler("XYZ"),
    Form::Euler("XZY"),
    Form::Euler("YXZ"),
    Form::Euler("YZX"),
    Form::Euler("ZXY"),
    Form::Euler("ZYX"),
];

/// glam's independent composition of `order` ("ABC": A first about fixed axes).
fn euler_reference(order: &str, a: DVec3) -> DQuat {
    let angle = |c: char| match c {
        'X' => a.x,
        'Y' => a.y,
        _ => a.z,
    };
    let c: Vec<char> = order.chars().rev().collect();
    let rot = match (c[0], c[1], c[2]) {
        ('X', 'Y', 'Z') => EulerRot::XYZ,
        ('X', 'Z', 'Y') => EulerRot::XZY,
        ('Y', 'X', 'Z') => EulerRot::YXZ,
        ('Y', 'Z', 'X') => EulerRot::YZX,
        ('Z', 'X', 'Y') => EulerRot::ZXY,
        _ => EulerRot::ZYX,
    };
    DQuat::from_euler(rot, angle(c[0]), angle(c[1]), angle(c[2]))
}

/// One simulated row in meshgaze's world frame: head pose, two eye offsets, one gaze direction
/// (head frame), and the Euler angles the head rotation was made from.
#[derive(Debug, Clone)]
struct Row {
    head: DVec3,
    angles: DVec3,
    left: DVec3,
    right: DVec3,
    gaze: DVec3,
}

fn row() -> impl Strategy<Value = Row> {
    let v = |r: f64| (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| DVec3::new(x, y, z));
    (v(3.0), v(3.0), v(0.01), v(0.3)).prop_map(|(head, angles, jitter, g)| Row {
        head,
        angles,
        left: DVec3::new(0.032, 0.0, -0.01) + jitter,
        right: DVec3::new(-0.032, 0.0, -0.01) - jitter,
        gaze: (DVec3::NEG_Z + g).normalize(),
    })
}

/// Writes `rows` with the head in frame `head` (rotation in `form`) and the per-eye gaze in
/// frame `gaze_frame`, positions in mm and packed; returns the profile and the log.
fn write(
    rows: &[Row],
    head: &(String, Frame),
    eyes: &(String, Frame),
    form: Form,
) -> (String, String) {
    let (hf, gf) = (head.1, eyes.1);
    let rotation = match form {
        Form::Quaternion => {
            "rotation = { quaternion = [\"qx\", \"qy\", \"qz\", \"qw\"] }".to_string()
        }
        Form::DeriveW => {
            "rotation = { quaternion = [\"qx\", \"qy\", \"qz\"], w = \"derive\" }".to_string()
        }
        Form::Euler(o) => format!(
            "rotation = {{ euler = [\"ex\", \"ey\", \"ez\"], order = \"{o}\", unit = \"deg\" }}"
        ),
    };
    let profile = format!(
        "[table]\ndelimiter = \";\"\n[time]\ncolumn = \"time\"\nunit = \"ms\"\n[head]\nframe = {}\nunit = \"mm\"\nposition = \"head\"\n{rotation}\n[gaze]\nspace = \"head\"\nframe = {}\nunit = \"cm\"\ncombine = \"cyclopean\"\n[gaze.left]\norigin = [\"lx\", \"ly\", \"lz\"]\ndirection = \"ld\"\nvalid = {{ column = \"lv\", all_bits = 3 }}\n[gaze.right]\norigin = [\"rx\", \"ry\", \"rz\"]\ndirection = \"rd\"\nvalid = {{ column = \"rv\", equals = [31] }}\n",
        head.0, eyes.0
    );
    let mut log = String::from("time;head;qw;qz;qx;qy;ex;ey;ez;lx;ly;lz;ld;lv;rx;ry;rz;rd;rv;\n");
    for (i, r) in rows.iter().enumerate() {
        let world_q = euler_reference("ZXY", r.angles);
        // The head rotation in the head frame's own coordinates.
        let q = match form {
            Form::Euler(o) => euler_reference(o, r.angles),
            _ => hf.rotation_back(world_q),
        };
        let q = if matches!(form, Form::DeriveW) && q.w < 0.0 {
            -q
        } else {
            q
        };
        let p = hf.vector_back(r.head) * 1000.0;
        let v = |x: DVec3| gf.vector_back(hf.vector(x));
        let (l, rr, d) = (v(r.left) * 100.0, v(r.right) * 100.0, v(r.gaze));
        let e = r.angles * (180.0 / std::f64::consts::PI);
        writeln!(
            log,
            "{};\"{},{},{}\";{};{};{};{};{};{};{};{};{};{};\"({}, {}, {})\";31;{};{};{};[{} {} {}];31;",
            i * 10, p.x, p.y, p.z, q.w, q.z, q.x, q.y, e.x, e.y, e.z, l.x, l.y, l.z, d.x, d.y, d.z,
            rr.x, rr.y, rr.z, d.x, d.y, d.z
        )
        .unwrap();
    }
    (profile, log)
}

/// The world rays of the simulated rows, meshgaze's frame, for a head frame `hf`: the head
/// rotation is the head frame's own `q`, mapped to the world.
fn truth(rows: &[Row], hf: Frame, form: Form) -> Vec<(DVec3, DVec3)> {
    rows.iter()
        .map(|r| {
            let q_frame = match form {
                Form::Euler(o) => euler_reference(o, r.angles),
                _ => hf.rotation_back(euler_reference("ZXY", r.angles)),
            };
            let q = hf.rotation(q_frame);
            // The eye offsets and gaze are in the head frame's coordinates.
            let eye = hf.vector((r.left + r.right) * 0.5);
            (r.head + q * eye, q * hf.vector(r.gaze))
        })
        .collect()
}

fn read_text(profile: &str, log: &str) -> Result<meshgaze_gaze::formats::Converted, GazeError> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("P01.csv");
    std::fs::write(&path, log).unwrap();
    let p = Profile::parse("test", "test.toml", profile.to_string())?;
    read(&p, &path, &ConvertOptions::default())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]
    #[test]
    fn every_frame_and_rotation_form_reads_back_the_world_rays(
        rows in proptest::collection::vec(row(), 1..4),
        head in 0usize..5,
        eyes in 0usize..5,
        form in 0usize..FORMS.len(),
    ) {
        let frames = frames();
        let (hf, form) = (&frames[head], FORMS[form]);
        let (profile, log) = write(&rows, hf, &frames[eyes], form);
        let c = read_text(&profile, &log).unwrap();
        prop_assert_eq!(c.handedness, Some(hf.1));
        prop_assert_eq!(c.recording.samples.len(), rows.len());
        for (s, (origin, direction)) in c.recording.samples.iter().zip(truth(&rows, hf.1, form)) {
            prop_assert!(s.valid);
            let ray = s.gaze.world_ray().unwrap();
            let (o, d) = (hf.1.vector(ray.origin), hf.1.vector(ray.direction));
            prop_assert!((o - origin).length() < 1e-9, "{o} vs {origin}\n{profile}\n{log}");
            prop_assert!((d - direction.normalize()).length() < 1e-9, "{d} vs {direction}");
        }
    }
}

/// Canonical CSV bytes of a recording.
fn csv(r: &Recording) -> Vec<u8> {
    let mut v = Vec::new();
    r.write_csv(&mut v).unwrap();
    v
}

/// The Varjo XR plugin logger's layout (values as in crates/python/tests/test_formats.py).
const VARJO: &str = "Frame;CaptureTime;LogTime;HMDPosition;HMDRotation;GazeStatus;CombinedGazeForward;CombinedGazePosition\n\
1;2000000000;0.1;(0.000, 1.600, 0.000);(0.000, 0.000, 0.000, 1.000);VALID;(0.000, 0.000, 1.000);(0.030, 0.000, 0.000)\n\
2;2005000000;0.2;(0.000, 1.600, 0.000);(0.000, 0.000, 0.000, 1.000);INVALID;;\n\
3;2010000000;0.3;(1.000, 1.600, 0.000);(0.000, 1.000, 0.000, 0.000);ADJUST;(0.600, 0.000, 0.800);(0.030, 0.000, 0.000)\n";

fn same_bytes(format: Format, profile: &str, path: &Path) {
    let o = ConvertOptions::default();
    let a = convert(format, path, &o).unwrap();
    let b = read(&builtin::builtin(profile).unwrap(), path, &o).unwrap();
    assert_eq!(a.handedness, b.handedness);
    assert!(
        csv(&a.recording) == csv(&b.recording),
        "{format} and --profile {profile} differ"
    );
    // Header detection picks the profile.
    let (_, check) = LogSource::Detect.read(path, &o).unwrap();
    assert!(
        check.source.starts_with(&format!("--profile {profile} ")),
        "{}",
        check.source
    );
}

#[test]
fn the_varjo_profile_writes_the_adapters_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("P07.csv");
    std::fs::write(&path, VARJO).unwrap();
    same_bytes(Format::Varjo, "varjo", &path);
}

#[test]
fn the_tobii_pro_unity_profile_writes_the_adapters_bytes_on_the_real_log() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/realdata/engine-logs/tobii-pro-unity-vive-pro-eye.csv");
    if !path.exists() {
        eprintln!("skipped: {} is absent", path.display());
        return;
    }
    same_bytes(Format::TobiiProUnity, "tobii-pro-unity", &path);
}

#[test]
fn errors_name_the_profile_line_and_the_log_line_and_column() {
    let profile = "[time]\ncolumn = \"t\"\nunit = \"s\"\n[head]\nframe = \"unity\"\nposition = [\"x\", \"y\", \"z\"]\nrotation = { quaternion = [\"qx\", \"qy\", \"qz\", \"qw\"] }\n[gaze]\nspace = \"head\"\ndirection = [\"dx\", \"dy\", \"dz\"]\n";
    let header = "t,x,y,z,qx,qy,qz,qw,dx,dy,dz\n";
    // A missing column: the profile line naming it, the header line.
    let e = read_text(profile, "t,x,y,z,qx,qy,qz,qw,dx,dy\n0,0,0,0,0,0,0,1,0,0\n")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 1, column `dz`") && e.contains("line 10"),
        "{e}"
    );
    // A field that is not a number.
    let e = read_text(
        profile,
        &format!("{header}0,0,0,0,0,0,0,1,0,0,1\n0.1,0,abc,0,0,0,0,1,0,0,1\n"),
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("line 3, column `y`") && e.contains("not a number") && e.contains("line 6"),
        "{e}"
    );
    // A quaternion that is not unit length, with its row.
    let e = read_text(profile, &format!("{header}0,0,0,0,0,0,0,2,0,0,1\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 2, column `qx`") && e.contains("length 2.0"),
        "{e}"
    );
    // w = "derive" on a triplet longer than 1.
    let derive = profile.replace(
        "[\"qx\", \"qy\", \"qz\", \"qw\"] }",
        "[\"qx\", \"qy\", \"qz\"], w = \"derive\" }",
    );
    let e = read_text(&derive, &format!("{header}0,0,0,0,0.9,0.9,0,1,0,0,1\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 2, column `qx`") && e.contains("not the x, y, z of a unit quaternion"),
        "{e}"
    );
    // A short row is an invalid sample, counted; a zero quaternion too.
    let c = read_text(
        profile,
        &format!("{header}0,0,0,0,0,0,0,1,0,0,1\n0.1,0,0\n0.2,0,0,0,0,0,0,0,0,0,1\n"),
    )
    .unwrap();
    assert_eq!(
        c.recording
            .samples
            .iter()
            .map(|s| s.valid)
            .collect::<Vec<_>>(),
        [true, false, false]
    );
    assert_eq!(
        c.invalid_reasons,
        [
            ("row shorter than the header".to_string(), 1),
            ("zero head rotation".to_string(), 1)
        ]
    );
    // An unknown key names its line.
    let e = read_text(&profile.replace("space", "spcae"), header)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("test.toml: line 9:") && e.contains("spcae"),
        "{e}"
    );
}

#[test]
fn time_units_datetime_and_large_integer_clocks() {
    let profile = |unit: &str, extra: &str| {
        format!("[time]\ncolumn = \"t\"\nunit = \"{unit}\"\n{extra}[gaze]\nspace = \"world\"\nframe = \"openxr\"\norigin = \"o\"\ndirection = \"d\"\n")
    };
    let row = ";\"0,0,0\";\"0,0,-1\"\n";
    let log = |times: &[&str]| {
        format!(
            "t;o;d\n{}",
            times
                .iter()
                .map(|t| format!("{t}{row}"))
                .collect::<String>()
        )
    };
    let t = |c: meshgaze_gaze::formats::Converted| {
        c.recording.samples.iter().map(|s| s.t).collect::<Vec<_>>()
    };
    // 1e18 ns clocks keep their nanoseconds.
    let c = read_text(
        &profile("ns", ""),
        &log(&["1000878624422690001", "1000878624432730002"]),
    )
    .unwrap();
    assert_eq!(t(c), [0.0, 0.010040001]);
    let c = read_text(
        &profile("ticks100ns", ""),
        &log(&["638342802882596202", "638342802882675967"]),
    )
    .unwrap();
    assert!((t(c)[1] - 0.0079765).abs() < 1e-12);
    let fmt = "format = \"%m/%d/%Y %H:%M:%S%.f\"\n";
    let c = read_text(
        &profile("datetime", fmt),
        &log(&["06/21/2021 17:14:49.439", "06/21/2021 17:14:50.000"]),
    )
    .unwrap();
    assert!((t(c)[1] - 0.561).abs() < 1e-9);
    let e = read_text(&profile("datetime", fmt), &log(&["21.06.2021"]))
        .unwrap_err()
        .to_string();
    assert!(e.contains("does not match [time] format"), "{e}");
    // Time running backwards is kept, and noted for the self-check.
    let c = read_text(&profile("s", ""), &log(&["1.0", "0.5"])).unwrap();
    assert!(c
        .time_backwards
        .unwrap()
        .contains("runs backwards on line 3"));
    // Decimal commas.
    let comma = profile("s", "").replace("[time]", "[table]\ndecimal = \",\"\n[time]");
    let c = read_text(
        &comma,
        "t;o;d\n0,5;\"0;0;0\";\"0;0;-1\"\n1,5;\"0;0;0\";\"0;0;-1\"\n",
    )
    .unwrap();
    assert_eq!(t(c), [0.0, 1.0]);
}

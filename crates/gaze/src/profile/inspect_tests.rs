//! Tests of `inspect`: hand-written logs and the public lab logs in ../shared.

use super::*;
use crate::profile::spec::{self, ProfileSpec};

fn run(text: &str) -> Result<Inspection, GazeError> {
    inspect_reader(
        Box::new(std::io::Cursor::new(text.as_bytes().to_vec())),
        Path::new("fixture.csv"),
    )
}

/// The draft parses once a frame is given, and names the frame while it holds the placeholder.
fn check_draft(ins: &Inspection) -> ProfileSpec {
    let e = toml::from_str::<ProfileSpec>(&ins.draft())
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("unknown frame \"FILL IN\""),
        "{e}\n{}",
        ins.draft()
    );
    let d = ins.draft_with_frame("\"unity\"");
    toml::from_str(&d).unwrap_or_else(|e| panic!("{e}\n{d}"))
}

/// A head-space log: ticks, Euler head, per-eye unit rays in mm, validity codes.
fn sranipal_like() -> String {
    let mut s = String::from("time(100ns);frame;eye_valid_L;eye_valid_R;gaze_origin_L.x(mm);gaze_origin_L.y(mm);gaze_origin_L.z(mm);gaze_origin_R.x(mm);gaze_origin_R.y(mm);gaze_origin_R.z(mm);gazeL_x;gazeL_y;gazeL_z;gazeR_x;gazeR_y;gazeR_z;HeadPosX;HeadPosY;HeadPosZ;HeadRotX;HeadRotY;HeadRotZ;HeadRotW\n");
    for i in 0..200u64 {
        let a = i as f64 * 0.01;
        let (c, sn) = (a.cos(), a.sin());
        let v = if i % 10 == 0 { 25 } else { 31 };
        let k = (i / 2) as f64 * 0.01;
        let _ = writeln!(
            s,
            "{};{};{v};31;30;1;-2;-30;1;-2;{sn};0;{c};{sn};0;{c};0.1;1.6;{k};0;{};0;{}",
            638342802882596202 + i * 80_000,
            100 + i,
            k.sin(),
            k.cos()
        );
    }
    s
}

#[test]
fn a_head_space_log_with_two_eyes() {
    let ins = run(&sranipal_like()).unwrap();
    let r = ins.report();
    assert_eq!(ins.delimiter, b';');
    assert_eq!(
        (ins.times[0].column.as_str(), ins.times[0].unit),
        ("time(100ns)", TimeUnit::Ticks100ns)
    );
    assert!((ins.times[0].rate_hz - 125.0).abs() < 1.0, "{r}");
    let eyes = ins.gaze.eyes.as_ref().unwrap_or_else(|| panic!("{r}"));
    assert_eq!(ins.vectors[eyes.0.direction.unwrap()].stem, "gazeL");
    assert_eq!(ins.gaze.unit, Units::Mm);
    assert!(
        ins.repeated_head.is_some_and(|f| (f - 0.5).abs() < 0.01),
        "{r}"
    );
    assert!(r.contains("eye_valid_L: codes 31: 180, 25: 20"), "{r}");
    let spec = check_draft(&ins);
    let head = spec.head.unwrap();
    assert!(matches!(
        head.rotation,
        Some(spec::RotationSpec::Quaternion(_))
    ));
    let left = spec.gaze.left.unwrap();
    assert_eq!(left.valid.unwrap().list()[0].column, "eye_valid_L");
}

#[test]
fn datetime_packed_vectors_and_truthy_words_without_a_head() {
    let mut s = String::from("When,Dir,Origin,Ok,Rot\n");
    for i in 0..50 {
        let _ = writeln!(
            s,
            "06/21/2021 17:14:{:02}.{:03},\"(0.6, 0, 0.8)\",\"(1, {}, 2)\",{},\"0.1,0.2,0.3\"",
            49 + i / 100,
            (i % 100) * 10,
            1.5,
            if i % 5 == 0 { "False" } else { "True" }
        );
    }
    let ins = run(&s).unwrap();
    let r = ins.report();
    let t = &ins.times[0];
    assert_eq!(
        (t.unit, t.format.as_deref()),
        (TimeUnit::Datetime, Some("%m/%d/%Y %H:%M:%S%.f")),
        "{r}"
    );
    assert!((t.rate_hz - 100.0).abs() < 1.0, "{r}");
    assert!(
        ins.vectors
            .iter()
            .any(|v| v.packed && v.kind == VectorKind::Direction),
        "{r}"
    );
    assert!(
        ins.vectors
            .iter()
            .any(|v| v.packed && v.kind == VectorKind::QuaternionNoW),
        "{r}"
    );
    assert!(r.contains("Ok: words True: 40, False: 10"), "{r}");
    assert!(
        ins.gaze.world,
        "origins 2.7 m away and no head: world rays\n{r}"
    );
    let spec = check_draft(&ins);
    assert!(spec.head.is_none() && spec.gaze.space == spec::GazeSpace::World);
    assert_eq!(
        spec.time.unwrap().format.as_deref(),
        Some("%m/%d/%Y %H:%M:%S%.f")
    );
}

#[test]
fn seconds_angles_in_degrees_a_confidence_and_pose_log() {
    let mut s = String::from(
        "# exported\nt\tconfidence\tgaze_point_3d_x\tgaze_point_3d_y\tgaze_point_3d_z\n",
    );
    for i in 0..100 {
        let _ = writeln!(
            s,
            "{}\t{}\t{}\t-20\t500",
            10.0 + i as f64 / 120.0,
            0.5 + (i % 5) as f64 / 10.0,
            i
        );
    }
    let ins = run(&s).unwrap();
    assert_eq!(ins.times[0].unit, TimeUnit::S);
    assert_eq!(ins.comment, Some(b'#'));
    assert_eq!(ins.gaze.unit, Units::Mm, "{}", ins.report());
    let spec = check_draft(&ins);
    assert_eq!(spec.head.unwrap().from, spec::HeadSource::PoseLog);
    assert_eq!(spec.gaze.valid.unwrap().list()[0].min, Some(0.6));
    let ang = run("a,yaw_x,yaw_y,yaw_z\n1,10,350,5\n2,20,300,1\n3,30,200,0\n").unwrap();
    assert_eq!(
        ang.vectors[0].kind,
        VectorKind::Euler { degrees: true },
        "{}",
        ang.report()
    );
}

#[test]
fn header_only_and_empty_logs_are_clear_errors() {
    let e = run("a;b;c\n")
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("no data rows"), "{e}");
    let e = run("").err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("before its header"), "{e}");
    assert!(run("just one column\n1\n").is_err());
}

#[test]
fn axis_names_in_any_spelling() {
    for (n, stem, axis) in [
        ("a.x", "a", 0),
        ("a_y", "a", 1),
        ("Head Position. z", "Head Position", 2),
        ("RotW", "Rot", 3),
        ("o.x(mm)", "o", 0),
    ] {
        let (_, s, a) = axis_of(n).unwrap_or_else(|| panic!("{n}"));
        assert_eq!((s.as_str(), a), (stem, axis), "{n}");
    }
    assert!(axis_of("index").is_none() && axis_of("max").is_none());
    assert_eq!(side_of("gaze_direct_L"), Some(Side::Left));
    assert_eq!(side_of("eye_center0_3d"), Some(Side::Right));
    assert_eq!(side_of("gaze_point_3d"), None);
}

/// A real log from `shared/`, or `None` (with a note) when it is absent.
fn real(rel: &str) -> Option<Inspection> {
    let root = std::env::var("MESHGAZE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|_| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared"));
    let path = root.join("realdata/engine-logs/public").join(rel);
    if !path.exists() {
        eprintln!("skipped: {} is absent", path.display());
        return None;
    }
    let ins = inspect(&path).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("{}\n{}", ins.report(), ins.draft());
    check_draft(&ins);
    Some(ins)
}

fn vector<'a>(ins: &'a Inspection, stem: &str) -> &'a Vector {
    ins.vectors
        .iter()
        .find(|v| v.stem == stem)
        .unwrap_or_else(|| panic!("no {stem}\n{}", ins.report()))
}

#[test]
fn real_sranipal_log() {
    let Some(ins) = real("sranipal-eyedentify3d/TESTNA01_360VR_Fist3.csv") else {
        return;
    };
    let r = ins.report();
    assert_eq!(ins.delimiter, b';');
    let t = &ins.times[0];
    assert_eq!(
        (t.column.as_str(), t.unit),
        ("time(100ns)", TimeUnit::Ticks100ns)
    );
    assert!((t.rate_hz - 125.0).abs() < 5.0, "{r}");
    assert_eq!(vector(&ins, "gaze_direct_L").kind, VectorKind::Direction);
    assert_eq!(
        vector(&ins, "gaze_origin_R").kind,
        VectorKind::Position(Units::Mm)
    );
    assert_eq!(
        vector(&ins, "helmet_rot").kind,
        VectorKind::Euler { degrees: true }
    );
    assert!(
        r.contains("eye_valid_L: codes 31:")
            && r.contains("25:")
            && r.contains("24:")
            && r.contains("8:"),
        "{r}"
    );
    assert!(
        ins.repeated_head.is_some_and(|f| (0.2..0.3).contains(&f)),
        "{r}"
    );
    assert!(ins.gaze.eyes.is_some() && ins.gaze.unit == Units::Mm);
    assert!(ins.draft().contains("combine = \"cyclopean\""));
    let e = inspect(
        &ins.path
            .with_file_name("TESTVA03_2D_Spread9_HEADER_ONLY.csv"),
    )
    .err()
    .map(|e| e.to_string())
    .unwrap_or_default();
    assert!(e.contains("no data rows"), "{e}");
}

#[test]
fn real_pico_log() {
    let Some(ins) = real("pico-eyedentify3d/boxing_VR.csv") else {
        return;
    };
    let r = ins.report();
    assert_eq!(ins.delimiter, b'\t');
    let t = &ins.times[0];
    assert_eq!((t.column.as_str(), t.unit), ("Timeline", TimeUnit::S));
    assert!((t.rate_hz - 90.0).abs() < 3.0, "{r}");
    let comb = ins.gaze.combined.as_ref().unwrap_or_else(|| panic!("{r}"));
    assert_eq!(
        ins.vectors[comb.direction.unwrap_or(0)].stem,
        "Combine Eye Gaze Vector"
    );
    assert!(
        r.contains("Left Eye Pose Status: codes 52: 486, 0: 6"),
        "{r}"
    );
    assert_eq!(comb.valid.len(), 2, "{r}");
    assert!(ins.head_position.is_some() && ins.head_rotation.is_some());
}

#[test]
fn real_varjo_log() {
    let Some(ins) =
        real("varjo-base-export/varjobase_varjo_gaze_output_2021-06-21_17-14-49-439.csv")
    else {
        return;
    };
    let r = ins.report();
    let t = &ins.times[0];
    assert_eq!(
        (t.column.as_str(), t.unit),
        ("raw_timestamp", TimeUnit::Ns),
        "{r}"
    );
    let comb = ins.gaze.combined.as_ref().unwrap_or_else(|| panic!("{r}"));
    assert_eq!(
        ins.vectors[comb.direction.unwrap_or(0)].stem,
        "gaze_forward"
    );
    assert!(r.contains("status: codes 2: 4299"), "{r}");
    assert!(ins.draft().contains("from = \"pose-log\""));
}

#[test]
fn real_pupil_log() {
    let Some(ins) = real("pupil-core-player/core_gaze_positions_tutorial10.csv") else {
        return;
    };
    let r = ins.report();
    let t = &ins.times[0];
    assert_eq!(
        (t.column.as_str(), t.unit),
        ("gaze_timestamp", TimeUnit::S),
        "{r}"
    );
    let comb = ins.gaze.combined.as_ref().unwrap_or_else(|| panic!("{r}"));
    assert_eq!(ins.vectors[comb.point.unwrap_or(0)].stem, "gaze_point_3d");
    assert_eq!(ins.gaze.unit, Units::Mm);
    assert!(
        ins.draft()
            .contains("{ column = \"confidence\", min = 0.6 }"),
        "{r}"
    );
}

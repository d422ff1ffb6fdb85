//! Every log adapter on a small fixture written from the vendor's documented fields: the world
//! rays against values computed by hand (handedness, mm to m, x mirroring, head vs world,
//! validity and NaN, timestamps), and bad input (missing column, unparseable vector,
//! decreasing timestamps, a pose log that does not overlap) as errors naming file, line and
//! column.

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use meshgaze_gaze::formats::{
    convert, ConvertOptions, Converted, Eye, EyeFrame, Format, PoseJoin, SourceFrame,
};
use meshgaze_gaze::{Frame, Ray};

const EPS: f64 = 1e-6;

struct Dir(tempfile::TempDir);

impl Dir {
    fn new() -> Dir {
        Dir(tempfile::tempdir().expect("a temporary folder"))
    }
    fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.path().join(name);
        std::fs::write(&p, text).expect("the fixture is written");
        p
    }
}

fn read(format: Format, path: &Path, options: &ConvertOptions) -> Converted {
    convert(format, path, options).unwrap_or_else(|e| panic!("{format}: {e}"))
}

fn error(format: Format, path: &Path, options: &ConvertOptions) -> String {
    match convert(format, path, options) {
        Ok(_) => panic!("{format}: {} was accepted", path.display()),
        Err(e) => e.to_string(),
    }
}

/// The world ray of sample `i` in the log's frame; `None` when it is skipped.
fn ray(c: &Converted, i: usize) -> Option<Ray> {
    c.recording.samples[i].usable_ray()
}

fn close(a: DVec3, b: DVec3) -> bool {
    (a - b).length() < EPS
}

fn assert_ray(c: &Converted, i: usize, origin: [f64; 3], direction: [f64; 3]) {
    let r = ray(c, i).unwrap_or_else(|| panic!("sample {i} is usable"));
    let (o, d) = (
        DVec3::from_array(origin),
        DVec3::from_array(direction).normalize(),
    );
    assert!(
        close(r.origin, o) && close(r.direction, d),
        "sample {i}: {r:?}, expected {o} {d}"
    );
}

fn times(c: &Converted) -> Vec<f64> {
    c.recording.samples.iter().map(|s| s.t).collect()
}

fn assert_times(c: &Converted, expected: &[f64]) {
    let t = times(c);
    assert_eq!(t.len(), expected.len());
    for (a, b) in t.iter().zip(expected) {
        assert!((a - b).abs() < 1e-9, "{t:?} vs {expected:?}");
    }
}

/// Asserts that the error message `e` names every one of `parts`.
fn mentions(e: &str, parts: &[&str]) {
    for p in parts {
        assert!(e.contains(p), "{p:?} not in: {e}");
    }
}

fn opts() -> ConvertOptions {
    ConvertOptions::default()
}

const TOBII_HEADER: &str = "DeviceTimeStamp,CombinedGazeRayWorldOrigin,CombinedGazeRayWorldDirection,CombinedGazeRayWorldValid,Pose_Position,Pose_Rotation,Pose_Valid,LeftGazeOrigin,LeftGazeOriginValid,LeftGazeDirection,LeftGazeDirectionValid,RightGazeOrigin,RightGazeOriginValid,RightGazeDirection,RightGazeDirectionValid";

/// Head turned +90 deg about y in Unity (q = (0, sin 45, 0, cos 45)): local +z (forward) looks
/// along world +x, local -x (the left eye at -0.032) lands at world +z 0.032.
fn tobii_fixture(d: &Dir) -> PathBuf {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    d.file(
        "tobii.csv",
        &format!(
            "{TOBII_HEADER}\n\
             1000000,\"(1.0, 1.6, 2.0)\",\"(1.0, 0.0, 0.0)\",True,\"(1.0, 1.6, 2.0)\",\"(0.0, {h}, 0.0, {h})\",True,\"(-0.032, 0.0, 0.0)\",True,\"(0.0, 0.0, 1.0)\",True,\"(0.032, 0.0, 0.0)\",True,\"(0.0, 0.0, 1.0)\",True\n\
             1008333,\"(NaN, NaN, NaN)\",\"(0.0, 0.0, 0.0)\",False,\"(1.0, 1.6, 2.0)\",\"(0.0, 0.0, 0.0, 1.0)\",True,\"(NaN, NaN, NaN)\",False,\"(NaN, NaN, NaN)\",False,\"(0.032, 0.0, 0.0)\",True,\"(0.0, 0.0, 1.0)\",True\n\
             1016666,\"(0.5, 1.5, -1.0)\",\"(0.6, 0.0, 0.8)\",True,\"(0.5, 1.5, -1.0)\",\"(0.0, 0.0, 0.0, 1.0)\",True,\"(-0.03, 0.0, 0.0)\",True,\"(0.6, 0.0, 0.8)\",True,\"(0.03, 0.0, 0.0)\",True,\"(0.6, 0.0, 0.8)\",True\n"
        ),
    )
}

#[test]
fn tobii_pro_unity_world_and_head_forms_agree_with_hand_values() {
    let d = Dir::new();
    let p = tobii_fixture(&d);
    let world = read(Format::TobiiProUnity, &p, &opts());
    assert_eq!(world.handedness, Some(Frame::UNITY));
    assert_eq!(world.recording.subjects, vec!["tobii"]);
    assert_times(&world, &[0.0, 0.008333, 0.016666]);
    assert_ray(&world, 0, [1.0, 1.6, 2.0], [1.0, 0.0, 0.0]);
    assert!(ray(&world, 1).is_none() && !world.recording.samples[1].valid);
    assert_ray(&world, 2, [0.5, 1.5, -1.0], [0.6, 0.0, 0.8]);
    let head = read(
        Format::TobiiProUnity,
        &p,
        &ConvertOptions {
            eye_frame: Some(EyeFrame::Head),
            ..opts()
        },
    );
    assert_ray(&head, 0, [1.0, 1.6, 2.0], [1.0, 0.0, 0.0]);
    assert!(
        ray(&head, 1).is_none(),
        "the combined head ray needs both eyes"
    );
    assert_ray(&head, 2, [0.5, 1.5, -1.0], [0.6, 0.0, 0.8]);
    let left = read(
        Format::TobiiProUnity,
        &p,
        &ConvertOptions {
            eye_frame: Some(EyeFrame::Head),
            eye: Some(Eye::Left),
            ..opts()
        },
    );
    assert_ray(&left, 0, [1.0, 1.6, 2.032], [1.0, 0.0, 0.0]);
    // In meshgaze's right-handed frame the z mirror applies: (x, y, -z).
    let r = ray(&left, 0).unwrap();
    assert!(close(
        Frame::UNITY.vector(r.origin),
        DVec3::new(1.0, 1.6, -2.032)
    ));
    let right = read(
        Format::TobiiProUnity,
        &p,
        &ConvertOptions {
            eye_frame: Some(EyeFrame::Head),
            eye: Some(Eye::Right),
            ..opts()
        },
    );
    assert_ray(&right, 1, [1.032, 1.6, 2.0], [0.0, 0.0, 1.0]);
    let mirrored = read(
        Format::TobiiProUnity,
        &p,
        &ConvertOptions {
            mirror_x: true,
            ..opts()
        },
    );
    assert_ray(&mirrored, 2, [-0.5, 1.5, -1.0], [-0.6, 0.0, 0.8]);
}

#[test]
fn tobii_pro_unity_rejects_euler_rotations_and_bad_vectors() {
    let d = Dir::new();
    let text = std::fs::read_to_string(tobii_fixture(&d)).unwrap();
    let euler = d.file(
        "euler.csv",
        &text.replacen("\"(0.0, 0.0, 0.0, 1.0)\"", "\"(10.0, 20.0, 30.0)\"", 1),
    );
    let head = ConvertOptions {
        eye_frame: Some(EyeFrame::Head),
        ..opts()
    };
    let e = error(Format::TobiiProUnity, &euler, &head);
    mentions(&e, &["euler.csv", "line 3", "Pose_Rotation", "quaternion"]);
    let bad = d.file(
        "bad.csv",
        &text.replacen("\"(0.5, 1.5, -1.0)\"", "\"(0.5, 1.5)\"", 1),
    );
    let e = error(Format::TobiiProUnity, &bad, &opts());
    mentions(
        &e,
        &[
            "bad.csv",
            "line 4",
            "CombinedGazeRayWorldOrigin",
            "(0.5, 1.5)",
        ],
    );
    let back = d.file("back.csv", &text.replacen("1016666", "1000001", 1));
    let e = error(Format::TobiiProUnity, &back, &opts());
    mentions(&e, &["back.csv", "line 4", "DeviceTimeStamp", "decrease"]);
    let missing = d.file(
        "missing.csv",
        &text.replace("CombinedGazeRayWorldValid", "Valid"),
    );
    let e = error(Format::TobiiProUnity, &missing, &opts());
    mentions(
        &e,
        &[
            "missing.csv",
            "line 1",
            "`CombinedGazeRayWorldValid`",
            "looks like a tobii-pro-unity log",
        ],
    );
}

#[test]
fn a_header_of_another_format_names_that_format() {
    let d = Dir::new();
    let p = tobii_fixture(&d);
    let e = error(Format::Pupil, &p, &opts());
    mentions(
        &e,
        &[
            "line 1",
            "gaze_timestamp",
            "looks like a tobii-pro-unity log (try --from tobii-pro-unity)",
        ],
    );
    let unknown = d.file("unknown.csv", "a,b\n1,2\n");
    let e = error(Format::Sranipal, &unknown, &opts());
    mentions(
        &e,
        &["unknown.csv", "`timestamp`", "no format meshgaze knows"],
    );
    let varjo = d.file(
        "v.csv",
        "Frame;CaptureTime;LogTime;HMDPosition;HMDRotation;GazeStatus\n",
    );
    let e = error(Format::Canonical, &varjo, &opts());
    mentions(&e, &["missing column"]);
    assert_eq!(
        Format::detect(&["Frame;CaptureTime;LogTime;GazeStatus".to_string()]),
        Some(Format::Varjo)
    );
}

#[test]
fn tobii_xr_world_needs_no_pose_and_local_joins_the_pose_log() {
    let d = Dir::new();
    let p = d.file(
        "xr.csv",
        "Timestamp,GazeRay.Origin.x,GazeRay.Origin.y,GazeRay.Origin.z,GazeRay.Direction.x,GazeRay.Direction.y,GazeRay.Direction.z,GazeRay.IsValid\n\
         10.0,0.03,1.5,0,0,0,1,True\n\
         10.011,0.03,1.5,0,0,0,2,True\n\
         10.022,0,0,0,0,0,0,False\n",
    );
    let e = error(Format::TobiiXr, &p, &opts());
    mentions(&e, &["xr.csv", "--eye-frame"]);
    let world = read(
        Format::TobiiXr,
        &p,
        &ConvertOptions {
            eye_frame: Some(EyeFrame::World),
            ..opts()
        },
    );
    assert_times(&world, &[0.0, 0.011, 0.022]);
    assert_ray(&world, 1, [0.03, 1.5, 0.0], [0.0, 0.0, 1.0]);
    assert!(ray(&world, 2).is_none());
    // Local: the head moves 0.2 in x over 20 ms and is turned 180 deg about y at 10.02.
    let pose = d.file(
        "pose.csv",
        "timestamp,position,rotation\n10.0,\"(0, 1.5, 0)\",\"(0, 0, 0, 1)\"\n10.02,\"(0.2, 1.5, 0)\",\"(0, 0, 0, 1)\"\n10.04,\"(0.2, 1.5, 0)\",\"(0, 1, 0, 0)\"\n",
    );
    let local = ConvertOptions {
        eye_frame: Some(EyeFrame::Head),
        pose: Some(pose.clone()),
        ..opts()
    };
    let head = read(Format::TobiiXr, &p, &local);
    // Interpolated at 10.011: head x = 0.11, local origin (0.03, 0, 0) on top: 0.14; the 1.5 of
    // the log's local y adds to the head's 1.5.
    assert_ray(&head, 1, [0.14, 3.0, 0.0], [0.0, 0.0, 1.0]);
    let nearest = read(
        Format::TobiiXr,
        &p,
        &ConvertOptions {
            pose_join: PoseJoin::Nearest,
            ..local.clone()
        },
    );
    assert_ray(&nearest, 1, [0.23, 3.0, 0.0], [0.0, 0.0, 1.0]);
    let strict = read(
        Format::TobiiXr,
        &p,
        &ConvertOptions {
            pose_join: PoseJoin::Nearest,
            pose_tolerance_ms: 5.0,
            ..local.clone()
        },
    );
    assert!(
        ray(&strict, 1).is_none(),
        "9 ms from the nearest pose with a 5 ms tolerance"
    );
    assert_ray(&strict, 0, [0.03, 3.0, 0.0], [0.0, 0.0, 1.0]);
    let late = d.file("late.csv", "timestamp,position,rotation\n50,\"(0, 1.5, 0)\",\"(0, 0, 0, 1)\"\n51,\"(0, 1.5, 0)\",\"(0, 0, 0, 1)\"\n");
    let e = error(
        Format::TobiiXr,
        &p,
        &ConvertOptions {
            pose: Some(late),
            ..local
        },
    );
    mentions(
        &e,
        &[
            "xr.csv",
            "late.csv",
            "line 2",
            "`timestamp`",
            "does not overlap",
        ],
    );
}

#[test]
fn sranipal_mirrors_x_scales_mm_and_reads_the_bit_mask() {
    let d = Dir::new();
    let p = d.file(
        "sr.csv",
        "timestamp,combined.gaze_origin_mm,combined.gaze_direction_normalized,combined.eye_data_validata_bit_mask,left.gaze_origin_mm,left.gaze_direction_normalized,left.eye_data_validata_bit_mask\n\
         1000,\"(30, 2, -40)\",\"(0.6, 0, 0.8)\",3,\"(32, 0, 0)\",\"(0, 0, 1)\",31\n\
         1008,\"(30, 2, -40)\",\"(0.6, 0, 0.8)\",1,\"(32, 0, 0)\",\"(0, 0, 1)\",2\n\
         1016,\"(30, 2, -40)\",\"(0, 0.6, 0.8)\",31,\"(32, 0, 0)\",\"(0, 0, 1)\",31\n",
    );
    let e = error(Format::Sranipal, &p, &opts());
    mentions(&e, &["--pose"]);
    let pose = d.file(
        "hmd.csv",
        "timestamp,position.x,position.y,position.z,rotation.x,rotation.y,rotation.z,rotation.w\n1000,0,1.6,0,0,0,0,1\n1016,0,1.6,0,0,0,0,1\n",
    );
    let o = ConvertOptions {
        pose: Some(pose.clone()),
        ..opts()
    };
    let c = read(Format::Sranipal, &p, &o);
    assert_eq!(c.handedness, Some(Frame::UNITY));
    assert_times(&c, &[0.0, 0.008, 0.016]);
    // Device x points to the wearer's left: (30, 2, -40) mm -> Unity (-0.030, 0.002, -0.040) m.
    assert_ray(&c, 0, [-0.03, 1.602, -0.04], [-0.6, 0.0, 0.8]);
    assert!(ray(&c, 1).is_none(), "bit 1 (direction) clear");
    assert_ray(&c, 2, [-0.03, 1.602, -0.04], [0.0, 0.6, 0.8]);
    let left = read(
        Format::Sranipal,
        &p,
        &ConvertOptions {
            eye: Some(Eye::Left),
            ..o.clone()
        },
    );
    assert_ray(&left, 0, [-0.032, 1.6, 0.0], [0.0, 0.0, 1.0]);
    assert!(ray(&left, 1).is_none(), "bit 0 (origin) clear");
    let bad = d.file(
        "mask.csv",
        &std::fs::read_to_string(&p).unwrap().replace(",3,", ",x3,"),
    );
    let e = error(Format::Sranipal, &bad, &o);
    mentions(
        &e,
        &["mask.csv", "line 2", "combined.eye_data_validata_bit_mask"],
    );
}

#[test]
fn varjo_composes_the_head_pose_and_reads_status_and_empty_fields() {
    let d = Dir::new();
    let p = d.file(
        "varjo.csv",
        "Frame;CaptureTime;LogTime;HMDPosition;HMDRotation;GazeStatus;CombinedGazeForward;CombinedGazePosition\n\
         1;2000000000;0.1;(0.000, 1.600, 0.000);(0.000, 0.000, 0.000, 1.000);VALID;(0.000, 0.000, 1.000);(0.030, 0.000, 0.000)\n\
         2;2005000000;0.2;(0.000, 1.600, 0.000);(0.000, 0.000, 0.000, 1.000);INVALID;;\n\
         3;2010000000;0.3;(1.000, 1.600, 0.000);(0.000, 1.000, 0.000, 0.000);ADJUST;(0.600, 0.000, 0.800);(0.030, 0.000, 0.000)\n",
    );
    let c = read(Format::Varjo, &p, &opts());
    assert_times(&c, &[0.0, 0.005, 0.010]);
    assert_ray(&c, 0, [0.03, 1.6, 0.0], [0.0, 0.0, 1.0]);
    assert!(ray(&c, 1).is_none());
    // 180 deg about y: (x, y, z) -> (-x, y, -z).
    assert_ray(&c, 2, [0.97, 1.6, 0.0], [-0.6, 0.0, -0.8]);
    let mm = read(
        Format::Varjo,
        &p,
        &ConvertOptions {
            units: meshgaze_gaze::Units::Mm,
            ..opts()
        },
    );
    assert_ray(&mm, 2, [-0.029, 0.0016, 0.0], [-0.6, 0.0, -0.8]);
}

fn openxr_fixture(d: &Dir) -> PathBuf {
    let h = std::f64::consts::FRAC_1_SQRT_2;
    d.file(
        "oxr.csv",
        &format!(
            "time_ns,gaze_position,gaze_orientation,is_valid,confidence\n\
             5000000000,\"(0, 1.6, 0)\",\"(0, 0, 0, 1)\",1,0.9\n\
             5011000000,\"(0, 1.6, 0)\",\"(0, {h}, 0, {h})\",1,0.9\n\
             5022000000,\"(0, 1.6, 0)\",\"(0, 0, 0, 1)\",1,0.4\n\
             5033000000,\"(0, 1.6, 0)\",\"(0, 0, 0, 1)\",0,0.9\n"
        ),
    )
}

#[test]
fn openxr_gaze_poses_look_along_minus_z_and_unity_ones_along_plus_z() {
    let d = Dir::new();
    let p = openxr_fixture(&d);
    let e = error(Format::OpenXr, &p, &opts());
    mentions(&e, &["--eye-frame"]);
    let world = ConvertOptions {
        eye_frame: Some(EyeFrame::World),
        ..opts()
    };
    let c = read(Format::OpenXr, &p, &world);
    assert_eq!(c.handedness, Some(Frame::RIGHT));
    assert_times(&c, &[0.0, 0.011, 0.022, 0.033]);
    assert_ray(&c, 0, [0.0, 1.6, 0.0], [0.0, 0.0, -1.0]);
    // +90 deg about y turns -z into -x.
    assert_ray(&c, 1, [0.0, 1.6, 0.0], [-1.0, 0.0, 0.0]);
    assert!(ray(&c, 2).is_none(), "confidence 0.4 < 0.5");
    assert!(ray(&c, 3).is_none(), "is_valid = 0");
    let low = read(
        Format::OpenXr,
        &p,
        &ConvertOptions {
            min_confidence: Some(0.3),
            ..world.clone()
        },
    );
    assert!(ray(&low, 2).is_some());
    // Quest Pro through OVR: Unity's frame, forward +z; +90 deg about y turns +z into +x.
    let q = read(Format::QuestPro, &p, &world);
    assert_eq!(q.handedness, Some(Frame::UNITY));
    assert_ray(&q, 0, [0.0, 1.6, 0.0], [0.0, 0.0, 1.0]);
    assert_ray(&q, 1, [0.0, 1.6, 0.0], [1.0, 0.0, 0.0]);
    // Head space: the pose log's 180 deg about y turns -z into +z.
    let pose = d.file("head.csv", "timestamp,position,rotation\n5000000000,\"(1, 0, 0)\",\"(0, 1, 0, 0)\"\n5040000000,\"(1, 0, 0)\",\"(0, 1, 0, 0)\"\n");
    let head = read(
        Format::OpenXr,
        &p,
        &ConvertOptions {
            eye_frame: Some(EyeFrame::Head),
            pose: Some(pose),
            pose_tolerance_ms: 40.0,
            ..opts()
        },
    );
    assert_ray(&head, 0, [1.0, 1.6, 0.0], [0.0, 0.0, 1.0]);
}

#[test]
fn quest_pro_public_layout_keeps_both_eyes_or_combines_them() {
    let d = Dir::new();
    let row = |view: u32, x: f64, t: f64| {
        format!("{view},50,50,45,45,0,1.6,0,0,0,0,1,0,0,0,1,{x},1.6,0,{t}\n")
    };
    let text = format!(
        "ViewIndex,FOV1,FOV2,FOV3,FOV4,PositionX,PositionY,PositionZ,QuaternionX,QuaternionY,QuaternionZ,QuaternionW,GazeQX,GazeQY,GazeQZ,GazeQW,GazePosX,GazePosY,GazePosZ,timestep\n{}{}{}{}",
        row(0, -0.032, 0.0),
        row(1, 0.032, 0.0),
        row(0, -0.032, 11.0),
        row(1, 0.032, 11.0)
    );
    let p = d.file("quest.csv", &text);
    let e = error(Format::QuestPro, &p, &opts());
    mentions(&e, &["--source-frame"]);
    let unity = ConvertOptions {
        source_frame: Some(SourceFrame::Unity),
        ..opts()
    };
    let both = read(Format::QuestPro, &p, &unity);
    assert_eq!(both.recording.subjects, vec!["quest"]);
    assert_eq!(
        both.recording
            .samples
            .iter()
            .map(|s| s.index)
            .collect::<Vec<_>>(),
        vec![0, 1, 2, 3]
    );
    assert_times(&both, &[0.0, 0.011, 0.0, 0.011]);
    assert_ray(&both, 0, [-0.032, 1.6, 0.0], [0.0, 0.0, 1.0]);
    assert_ray(&both, 3, [0.032, 1.6, 0.0], [0.0, 0.0, 1.0]);
    let combined = read(
        Format::QuestPro,
        &p,
        &ConvertOptions {
            combine_eyes: true,
            source_frame: Some(SourceFrame::OpenXr),
            ..opts()
        },
    );
    assert_eq!(combined.handedness, Some(Frame::RIGHT));
    assert_times(&combined, &[0.0, 0.011]);
    assert_ray(&combined, 1, [0.0, 1.6, 0.0], [0.0, 0.0, -1.0]);
    let right = read(
        Format::QuestPro,
        &p,
        &ConvertOptions {
            eye: Some(Eye::Right),
            ..unity
        },
    );
    assert_eq!(right.recording.samples.len(), 2);
    assert_ray(&right, 0, [0.032, 1.6, 0.0], [0.0, 0.0, 1.0]);
}

#[test]
fn pico_euler_angles_follow_unitys_order_and_status_52() {
    let d = Dir::new();
    let p = d.file(
        "pico.csv",
        "Timeline,Head Position. x,Head Position. y,Head Position. z,Head Rotation. x,Head Rotation. y,Head Rotation. z,Combine Eye Gaze Vector. x,Combine Eye Gaze Vector. y,Combine Eye Gaze Vector. z,Left Eye Pose Status,Right Eye Pose Status\n\
         0.0,0,1.6,0,0,90,0,0,0,1,52,52\n\
         0.0111,0,1.6,0,90,0,0,0,0,1,52,52\n\
         0.0222,0,1.6,0,90,90,0,0,0,1,52,52\n\
         0.0333,0,1.6,0,0,0,0,0,0,1,0,52\n",
    );
    let c = read(Format::Pico, &p, &opts());
    assert_times(&c, &[0.0, 0.0111, 0.0222, 0.0333]);
    assert_ray(&c, 0, [0.0, 1.6, 0.0], [1.0, 0.0, 0.0]);
    // Pitch +90 about x looks down in Unity.
    assert_ray(&c, 1, [0.0, 1.6, 0.0], [0.0, -1.0, 0.0]);
    // x first, then y: Ry(90) Rx(90) (0, 0, 1) = Ry(90) (0, -1, 0) = (0, -1, 0).
    assert_ray(&c, 2, [0.0, 1.6, 0.0], [0.0, -1.0, 0.0]);
    assert!(ray(&c, 3).is_none());
    let no_position = d.file(
        "pico2.csv",
        &std::fs::read_to_string(&p)
            .unwrap()
            .replace("Head Position", "HeadPos"),
    );
    let e = error(Format::Pico, &no_position, &opts());
    mentions(&e, &["`Head Position`", "line 1"]);
}

#[test]
fn pupil_flips_y_scales_mm_and_drops_low_confidence() {
    let d = Dir::new();
    let p = d.file(
        "gaze_positions.csv",
        "gaze_timestamp,world_index,confidence,norm_pos_x,norm_pos_y,gaze_point_3d_x,gaze_point_3d_y,gaze_point_3d_z,eye_center0_3d_x,eye_center0_3d_y,eye_center0_3d_z,gaze_normal0_x,gaze_normal0_y,gaze_normal0_z,eye_center1_3d_x,eye_center1_3d_y,eye_center1_3d_z,gaze_normal1_x,gaze_normal1_y,gaze_normal1_z\n\
         100.0,0,0.9,0.5,0.5,100,50,1000,30,10,-20,0,0.6,0.8,-30,10,-20,0,0,1\n\
         100.01,0,0.3,0.5,0.5,100,50,1000,30,10,-20,0,0.6,0.8,,,,,,\n\
         100.02,1,0.95,0.5,0.5,0,0,500,30,10,-20,0,0.6,0.8,,,,,,\n",
    );
    let pose = d.file("cam.csv", "timestamp,position,rotation\n100.0,\"(0, 1.6, 0)\",\"(0, 0, 0, 1)\"\n100.02,\"(0, 1.6, 0)\",\"(0, 0, 0, 1)\"\n");
    let o = ConvertOptions {
        pose: Some(pose),
        ..opts()
    };
    let c = read(Format::Pupil, &p, &o);
    assert_times(&c, &[0.0, 0.01, 0.02]);
    assert_ray(&c, 0, [0.0, 1.6, 0.0], [0.1, -0.05, 1.0]);
    assert!(ray(&c, 1).is_none(), "confidence 0.3 < 0.6");
    assert_ray(&c, 2, [0.0, 1.6, 0.0], [0.0, 0.0, 1.0]);
    let right = read(
        Format::Pupil,
        &p,
        &ConvertOptions {
            eye: Some(Eye::Right),
            ..o.clone()
        },
    );
    assert_ray(&right, 0, [0.03, 1.59, -0.02], [0.0, -0.6, 0.8]);
    let left = read(
        Format::Pupil,
        &p,
        &ConvertOptions {
            eye: Some(Eye::Left),
            min_confidence: Some(0.0),
            ..o
        },
    );
    assert_ray(&left, 0, [-0.03, 1.59, -0.02], [0.0, 0.0, 1.0]);
    assert!(ray(&left, 1).is_none(), "a monocular row has no eye 1");
    let c = &left.recording.skip_counts();
    assert_eq!((c.flagged_invalid, c.non_finite), (0, 2));
}

#[test]
fn head_rotation_of_a_pose_log_applies_to_local_rays() {
    // A sanity check of the shared join against glam: rotated pose, local eye offset.
    let d = Dir::new();
    let q = DQuat::from_rotation_x(0.3) * DQuat::from_rotation_y(-1.1);
    let p = d.file("xr.csv", "Timestamp,GazeRay.Origin,GazeRay.Direction,GazeRay.IsValid\n1,\"(0.03, 0.01, 0.05)\",\"(0.1, 0.2, 0.9)\",True\n");
    let pose = d.file(
        "pose.csv",
        &format!(
            "timestamp,position,rotation\n1,\"(0.5, 1.7, -2)\",\"({}, {}, {}, {})\"\n",
            q.x, q.y, q.z, q.w
        ),
    );
    let c = read(
        Format::TobiiXr,
        &p,
        &ConvertOptions {
            eye_frame: Some(EyeFrame::Head),
            pose: Some(pose),
            ..opts()
        },
    );
    let o = DVec3::new(0.5, 1.7, -2.0) + q * DVec3::new(0.03, 0.01, 0.05);
    let dir = q * DVec3::new(0.1, 0.2, 0.9);
    assert_ray(&c, 0, o.to_array(), dir.to_array());
}

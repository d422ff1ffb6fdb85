//! A simulated recording written out in every vendor format (in that vendor's frame, units and
//! layout) and read back through its adapter casts bit-identical hits to the canonical CSV.
//! It lives here, not in meshgaze-gaze, because it needs the simulator and the caster, which
//! both depend on meshgaze-gaze.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3, EulerRot};
use meshgaze_gaze::formats::{convert, ConvertOptions, Eye, EyeFrame, Format, SourceFrame};
use meshgaze_gaze::{Frame, Recording, SampleGaze, Scene};
use meshgaze_mesh::procedural;
use meshgaze_sampling::{acquire, Caster, FaceHits, SamplingParams};
use meshgaze_simulate::{simulate, SimulatorParams};
use proptest::prelude::*;

/// One sample of the canonical recording, in meshgaze's right-handed frame (metres).
struct S {
    t: f64,
    valid: bool,
    p: DVec3,
    q: DQuat,
    e: DVec3,
    g: DVec3,
    origin: DVec3,
    dir: DVec3,
}

fn samples(r: &Recording) -> Vec<S> {
    r.samples
        .iter()
        .map(|s| {
            let SampleGaze::Head {
                head_position: p,
                head_rotation: q,
                eye_offset: e,
                gaze: g,
            } = s.gaze
            else {
                panic!("the simulator writes the head form")
            };
            let w = s.gaze.world_ray();
            S {
                t: s.t,
                valid: s.valid,
                p,
                q,
                e,
                g,
                origin: w.map_or(DVec3::NAN, |w| w.origin),
                dir: w.map_or(DVec3::NAN, |w| w.direction),
            }
        })
        .collect()
}

/// Unity's frame: z mirrored, quaternions `(-x, -y, z, w)`.
fn u(v: DVec3) -> DVec3 {
    Frame::UNITY.vector(v)
}
fn uq(q: DQuat) -> DQuat {
    Frame::UNITY.rotation(q)
}

fn v3(v: DVec3) -> String {
    format!("\"({}, {}, {})\"", v.x, v.y, v.z)
}
fn q4(q: DQuat) -> String {
    format!("\"({}, {}, {}, {})\"", q.x, q.y, q.z, q.w)
}
fn split(v: DVec3) -> String {
    format!("{},{},{}", v.x, v.y, v.z)
}

/// The gaze pose whose forward axis (`forward`) points along `d`.
fn look(forward: DVec3, d: DVec3) -> DQuat {
    if d.is_finite() {
        DQuat::from_rotation_arc(forward, d)
    } else {
        DQuat::from_xyzw(f64::NAN, f64::NAN, f64::NAN, f64::NAN)
    }
}

/// A Unity-frame head pose log on the gaze log's clock (`scale`: log units per second).
fn pose_log(s: &[S], scale: f64) -> String {
    let mut out = "timestamp,position,rotation\n".to_string();
    for x in s {
        writeln!(out, "{},{},{}", x.t * scale, v3(u(x.p)), q4(uq(x.q))).unwrap();
    }
    out
}

/// Each format's files and options, from the canonical samples.
fn files(s: &[S], subject: &str, dir: &Path) -> Vec<(Format, PathBuf, ConvertOptions)> {
    let file = |name: &str, text: String| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    };
    let base = ConvertOptions {
        subject: Some(subject.to_string()),
        ..ConvertOptions::default()
    };
    let flag = |v: bool| if v { "True" } else { "False" };
    let mut out = Vec::new();

    let mut tobii = "DeviceTimeStamp,CombinedGazeRayWorldOrigin,CombinedGazeRayWorldDirection,CombinedGazeRayWorldValid,Pose_Position,Pose_Rotation,Pose_Valid,LeftGazeOrigin,LeftGazeOriginValid,LeftGazeDirection,LeftGazeDirectionValid,RightGazeOrigin,RightGazeOriginValid,RightGazeDirection,RightGazeDirectionValid\n".to_string();
    for x in s {
        let local = format!(
            "{},{},{},{}",
            v3(u(x.e)),
            flag(x.valid),
            v3(u(x.g)),
            flag(x.valid)
        );
        writeln!(
            tobii,
            "{},{},{},{},{},{},True,{local},{local}",
            x.t * 1e6,
            v3(u(x.origin)),
            v3(u(x.dir)),
            flag(x.valid),
            v3(u(x.p)),
            q4(uq(x.q))
        )
        .unwrap();
    }
    let tobii = file("tobii.csv", tobii);
    out.push((Format::TobiiProUnity, tobii.clone(), base.clone()));
    out.push((
        Format::TobiiProUnity,
        tobii,
        ConvertOptions {
            eye_frame: Some(EyeFrame::Head),
            eye: Some(Eye::Left),
            ..base.clone()
        },
    ));

    let pose_s = file("pose_s.csv", pose_log(s, 1.0));
    let (mut world, mut local) = (String::new(), String::new());
    let line = |t: f64, o: DVec3, d: DVec3, v: bool| {
        format!("{t},{},{},{}\n", v3(u(o)), v3(u(d)), flag(v))
    };
    for x in s {
        world.push_str(&line(x.t, x.origin, x.dir, x.valid));
        local.push_str(&line(x.t, x.e, x.g, x.valid));
    }
    let header = "Timestamp,GazeRay.Origin,GazeRay.Direction,GazeRay.IsValid\n";
    out.push((
        Format::TobiiXr,
        file("xr_world.csv", format!("{header}{world}")),
        ConvertOptions {
            eye_frame: Some(EyeFrame::World),
            ..base.clone()
        },
    ));
    out.push((
        Format::TobiiXr,
        file("xr_local.csv", format!("{header}{local}")),
        ConvertOptions {
            eye_frame: Some(EyeFrame::Head),
            pose: Some(pose_s.clone()),
            ..base.clone()
        },
    ));

    // SRanipal's device frame: Unity's with x negated, origins in mm.
    let dev = |v: DVec3| DVec3::new(-v.x, v.y, v.z);
    let mut sr = "timestamp,combined.gaze_origin_mm,combined.gaze_direction_normalized,combined.eye_data_validata_bit_mask\n".to_string();
    for x in s {
        let mask = if x.valid { 31 } else { 0 };
        writeln!(
            sr,
            "{},{},{},{mask}",
            x.t * 1e3,
            v3(dev(u(x.e)) * 1000.0),
            v3(dev(u(x.g)))
        )
        .unwrap();
    }
    out.push((
        Format::Sranipal,
        file("sr.csv", sr),
        ConvertOptions {
            pose: Some(file("pose_ms.csv", pose_log(s, 1e3))),
            ..base.clone()
        },
    ));

    let plain = |v: DVec3| format!("({}, {}, {})", v.x, v.y, v.z);
    let mut varjo = "Frame;CaptureTime;LogTime;HMDPosition;HMDRotation;GazeStatus;CombinedGazeForward;CombinedGazePosition\n".to_string();
    for (k, x) in s.iter().enumerate() {
        let q = uq(x.q);
        let status = if x.valid { "VALID" } else { "INVALID" };
        writeln!(
            varjo,
            "{k};{};{};{};({}, {}, {}, {});{status};{};{}",
            x.t * 1e9,
            x.t,
            plain(u(x.p)),
            q.x,
            q.y,
            q.z,
            q.w,
            plain(u(x.g)),
            plain(u(x.e))
        )
        .unwrap();
    }
    out.push((Format::Varjo, file("varjo.csv", varjo), base.clone()));

    let mut oxr = "time_ns,gaze_position,gaze_orientation,is_valid,confidence\n".to_string();
    for x in s {
        let q = look(DVec3::NEG_Z, x.dir);
        writeln!(
            oxr,
            "{},{},{},{},1",
            x.t * 1e9,
            v3(x.origin),
            q4(q),
            x.valid as u8
        )
        .unwrap();
    }
    out.push((
        Format::OpenXr,
        file("oxr.csv", oxr),
        ConvertOptions {
            eye_frame: Some(EyeFrame::World),
            ..base.clone()
        },
    ));

    // The public Quest Pro layout has no validity column: invalid samples carry NaN.
    let mut quest = "ViewIndex,FOV1,FOV2,FOV3,FOV4,PositionX,PositionY,PositionZ,QuaternionX,QuaternionY,QuaternionZ,QuaternionW,GazeQX,GazeQY,GazeQZ,GazeQW,GazePosX,GazePosY,GazePosZ,timestep\n".to_string();
    for x in s {
        let (o, d) = if x.valid {
            (x.origin, x.dir)
        } else {
            (DVec3::NAN, DVec3::NAN)
        };
        let q = look(DVec3::NEG_Z, d);
        writeln!(
            quest,
            "0,50,50,45,45,{},{},{},{},{},{},{},{}",
            split(x.p),
            x.q.x,
            x.q.y,
            x.q.z,
            x.q.w,
            format_args!("{},{},{},{}", q.x, q.y, q.z, q.w),
            split(o),
            x.t * 1e3
        )
        .unwrap();
    }
    out.push((
        Format::QuestPro,
        file("quest.csv", quest),
        ConvertOptions {
            source_frame: Some(SourceFrame::OpenXr),
            eye: Some(Eye::Left),
            ..base.clone()
        },
    ));

    let mut pico = "Timeline,Head Position. x,Head Position. y,Head Position. z,Head Rotation. x,Head Rotation. y,Head Rotation. z,Combine Eye Gaze Point. x,Combine Eye Gaze Point. y,Combine Eye Gaze Point. z,Combine Eye Gaze Vector. x,Combine Eye Gaze Vector. y,Combine Eye Gaze Vector. z,Left Eye Pose Status,Right Eye Pose Status\n".to_string();
    for x in s {
        let (ey, ex, ez) = uq(x.q).normalize().to_euler(EulerRot::YXZ);
        let status = if x.valid { 52 } else { 0 };
        writeln!(
            pico,
            "{},{},{},{},{},{},{},{status},{status}",
            x.t,
            split(u(x.p)),
            ex.to_degrees(),
            ey.to_degrees(),
            ez.to_degrees(),
            split(u(x.e)),
            split(u(x.g))
        )
        .unwrap();
    }
    out.push((Format::Pico, file("pico.csv", pico), base.clone()));

    // Pupil: the OpenCV camera frame is Unity's with y negated, in mm.
    let cv = |v: DVec3| DVec3::new(v.x, -v.y, v.z);
    let mut pupil = "gaze_timestamp,confidence,gaze_point_3d_x,gaze_point_3d_y,gaze_point_3d_z,eye_center0_3d_x,eye_center0_3d_y,eye_center0_3d_z,gaze_normal0_x,gaze_normal0_y,gaze_normal0_z\n".to_string();
    for x in s {
        let c = if x.valid { 1.0 } else { 0.0 };
        let g = cv(u(x.g));
        writeln!(
            pupil,
            "{},{c},{},{},{}",
            x.t,
            split(g * 1000.0),
            split(cv(u(x.e)) * 1000.0),
            split(g)
        )
        .unwrap();
    }
    out.push((
        Format::Pupil,
        file("gaze_positions.csv", pupil),
        ConvertOptions {
            eye: Some(Eye::Right),
            pose: Some(pose_s),
            ..base
        },
    ));
    out
}

/// The same scene in Unity's frame: positions and rotations mirrored, yaws negated.
fn unity_scene(scene: &Scene) -> Scene {
    let mut s = scene.clone();
    s.handedness = Frame::UNITY;
    let [x, y, z] = scene.mesh_position;
    s.mesh_position = [x, y, -z];
    let [qx, qy, qz, qw] = scene.mesh_rotation;
    s.mesh_rotation = [-qx, -qy, qz, qw];
    s.turntable.speed_deg_s = -scene.turntable.speed_deg_s;
    s.turntable.start_yaw_deg = -scene.turntable.start_yaw_deg;
    for v in s.turntable.start_yaw_deg_by_subject.values_mut() {
        *v = -*v;
    }
    s
}

fn hits(mesh: &meshgaze_mesh::Mesh, caster: &Caster, r: &Recording, scene: &Scene) -> FaceHits {
    acquire(mesh, caster, r, scene, &SamplingParams::default(), &|_| {}).0
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]
    #[test]
    fn every_format_casts_the_hits_of_the_canonical_csv(seed in 0u64..1_000_000) {
        let mesh = procedural::icosphere(0.5, 3);
        let params = SimulatorParams {
            observers: 1,
            duration_s: 4.0,
            rate_hz: 30.0,
            seed,
            invalid_fraction: 0.2,
            ..SimulatorParams::default()
        };
        let sim = simulate(&mesh, None, &params, &|_| {}).unwrap();
        let mut text = Vec::new();
        sim.recording.write_csv(&mut text).unwrap();
        let canonical = Recording::read(text.as_slice(), Path::new("recording.csv")).unwrap();
        let caster = Caster::new(&mesh);
        let expected = hits(&mesh, &caster, &canonical, &sim.scene);
        prop_assert!(expected.face_hits.iter().any(|&h| h > 0), "the simulation hits the mesh");
        let dir = tempfile::tempdir().unwrap();
        let s = samples(&canonical);
        let unity = unity_scene(&sim.scene);
        for (format, path, options) in files(&s, &canonical.subjects[0], dir.path()) {
            let c = convert(format, &path, &options).map_err(|e| TestCaseError::fail(e.to_string()))?;
            prop_assert_eq!(c.recording.samples.len(), canonical.samples.len());
            let scene = match c.handedness {
                Some(Frame::UNITY) => &unity,
                _ => &sim.scene,
            };
            let got = hits(&mesh, &caster, &c.recording, scene);
            prop_assert!(got.face_hits == expected.face_hits, "{} ({:?})", format, options);
            prop_assert!(got.face_hits_odd == expected.face_hits_odd, "{}", format);
            prop_assert!(got.face_hits_by_subject == expected.face_hits_by_subject, "{}", format);
        }
    }
}

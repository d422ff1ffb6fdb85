//! Frames: handedness, units and turntable poses, end to end from CSV text to per-face hits.

use std::path::Path;

use glam::{DQuat, DVec3};
use meshgaze_gaze::{Recording, Scene};
use meshgaze_mesh::{procedural, Mesh};
use meshgaze_sampling::{sample_recording, Caster, FaceHits, SamplingParams, Strategy};

fn hits(mesh: &Mesh, csv: &str, scene: &Scene, params: &SamplingParams) -> FaceHits {
    let rec = Recording::read(csv.as_bytes(), Path::new("test.csv")).unwrap();
    let rays = rec.mesh_rays(scene, mesh.aabb_diagonal() as f64);
    let caster = Caster::new(mesh);
    sample_recording(mesh, &caster, rec.subjects.len(), &rays, params, &|_| {}).0
}

/// One subject looking at a sphere from a moving head, as CSV rows in right-handed metres
/// (mirror = false, scale = 1) or Unity's frame and/or millimetres.
fn recording(mirror: bool, scale: f64) -> String {
    let m = |v: DVec3| {
        if mirror {
            DVec3::new(v.x, v.y, -v.z)
        } else {
            v
        }
    };
    let mq = |q: DQuat| {
        if mirror {
            DQuat::from_xyzw(-q.x, -q.y, q.z, q.w)
        } else {
            q
        }
    };
    let mut s = String::from(
        "subject,t,head_x,head_y,head_z,head_qx,head_qy,head_qz,head_qw,eye_x,eye_y,eye_z,gaze_x,gaze_y,gaze_z\n",
    );
    for i in 0..60 {
        let t = i as f64 / 90.0;
        let head = DVec3::new(0.3 + 0.01 * (i as f64).sin(), 1.55, 1.6);
        let rot = DQuat::from_rotation_y(0.15 + 0.01 * i as f64) * DQuat::from_rotation_x(-0.1);
        let eye = DVec3::new(0.0, 0.02, -0.05);
        // Look at a point that wanders over the sphere, expressed in the head frame.
        let target = DVec3::new(
            0.05 * (i as f64 * 0.3).cos(),
            1.2 + 0.05 * (i as f64 * 0.2).sin(),
            0.1,
        );
        let origin = head + rot * eye;
        let gaze = rot.inverse() * (target - origin).normalize();
        let (p, q, e, g) = (m(head) * scale, mq(rot), m(eye) * scale, m(gaze));
        s += &format!(
            "P1,{t},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
            p.x, p.y, p.z, q.x, q.y, q.z, q.w, e.x, e.y, e.z, g.x, g.y, g.z
        );
    }
    s
}

#[test]
fn right_handed_unity_metres_and_millimetres_give_identical_hits() {
    let mesh = procedural::icosphere(1.0, 5);
    let params = SamplingParams {
        seed: 5,
        ..Default::default()
    };
    let scene = |unity: bool, mm: bool| {
        let k = if mm { 1000.0 } else { 1.0 };
        let z = if unity { -0.05 } else { 0.05 };
        let mut s: Scene = toml::from_str(&format!(
            "units = \"{}\"\nhandedness = \"{}\"\nmesh_position = [0.0, {}, {}]\nmesh_size = {}\n[turntable]\nspeed_deg_s = {}\nstart_yaw_deg = {}\n",
            if mm { "mm" } else { "m" },
            if unity { "unity" } else { "right" },
            1.2 * k,
            z * k,
            0.3 * k,
            if unity { -15.0 } else { 15.0 },
            if unity { -40.0 } else { 40.0 },
        ))
        .unwrap();
        s.mesh_rotation = if unity {
            [-0.0, -0.2, 0.0, 1.0]
        } else {
            [0.0, 0.2, 0.0, 1.0]
        };
        s
    };
    let reference = hits(&mesh, &recording(false, 1.0), &scene(false, false), &params);
    let kept: u32 = reference.face_hits.iter().sum();
    assert!(kept > 60 * 100 * 9 / 10, "most rays hit the sphere: {kept}");
    for (unity, mm) in [(true, false), (false, true), (true, true)] {
        let k = if mm { 1000.0 } else { 1.0 };
        let other = hits(&mesh, &recording(unity, k), &scene(unity, mm), &params);
        assert_eq!(other, reference, "unity = {unity}, mm = {mm}");
    }
    // A wrong handedness is noticed: reading the Unity log as right-handed changes the hits.
    let wrong = hits(&mesh, &recording(true, 1.0), &scene(false, false), &params);
    assert_ne!(wrong, reference);
}

#[test]
fn fixed_gaze_on_a_turntable_hits_the_analytically_rotated_faces() {
    // A 1 x 1 plane of 60 x 60 quads facing +z, at the world origin, turning at 15 deg/s.
    let n = 60;
    let mesh = procedural::grid_plane(1.0, n);
    let scene: Scene = toml::from_str("[turntable]\nspeed_deg_s = 15\n").unwrap();
    let origin = DVec3::new(1.2, 0.07, 2.0);
    let dir = (DVec3::new(-0.33, 0.037, 0.0) - origin).normalize();
    let mut csv = String::from("subject,t,origin_x,origin_y,origin_z,dir_x,dir_y,dir_z\n");
    let times: Vec<f64> = (0..40).map(|i| i as f64 * 0.075).collect();
    for t in &times {
        csv += &format!(
            "A,{t},{},{},{},{},{},{}\n",
            origin.x, origin.y, origin.z, dir.x, dir.y, dir.z
        );
    }
    let params = SamplingParams {
        strategy: Strategy::Srs,
        ..Default::default()
    };
    let got = hits(&mesh, &csv, &scene, &params);
    let mut expected = vec![0u32; mesh.faces.len()];
    for t in &times {
        // World to mesh is a rotation by -theta about y: (x, z) -> (x cos + ... ).
        let th = (15.0 * t).to_radians();
        let rot = |v: DVec3| {
            DVec3::new(
                v.x * th.cos() - v.z * th.sin(),
                v.y,
                v.x * th.sin() + v.z * th.cos(),
            )
        };
        let (o, d) = (rot(origin), rot(dir));
        let p = o + d * (-o.z / d.z);
        let (fx, fy) = ((p.x + 0.5) * n as f64, (p.y + 0.5) * n as f64);
        let (i, j) = (fx.floor() as usize, fy.floor() as usize);
        let face = 2 * (j * n + i) + usize::from(fy - j as f64 > fx - i as f64);
        expected[face] += 1;
    }
    assert_eq!(got.face_hits, expected);
    let moved = expected.iter().filter(|&&h| h > 0).count();
    assert!(moved >= 4, "the hit moves across faces: {moved}");
}

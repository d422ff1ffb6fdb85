//! The viewer end to end in headless Chromium, driven over WebDriver (`chromedriver`): the mesh
//! is drawn, a known map shows its colours at known pixels, dragging one view moves the other,
//! and a 1 M-face mesh loads and orbits (times printed for docs/performance.md). Screenshots go
//! to `target/web-screenshots/`. Skipped, with a note, where `/usr/bin/chromium` is absent.

mod support;

use std::path::Path;
use std::time::Instant;

use meshgaze_mesh::procedural::icosphere;
use meshgaze_web::{start_viewer, Catalog};
use serde_json::{json, Value};
use support::browser::Browser;
use support::{half_maps, request, write_obj};

fn close(got: [i64; 3], want: [i64; 3], what: &str) {
    let d = got
        .iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .max()
        .unwrap_or(255);
    assert!(d <= 3, "{what}: {got:?}, expected {want:?}");
}

/// Jet at 1 and 0 (meshgaze-map: dark red and dark blue), unlit, and the white background.
const RED: [i64; 3] = [128, 0, 0];
const BLUE: [i64; 3] = [0, 0, 128];
const WHITE: [i64; 3] = [255, 255, 255];

#[test]
fn the_viewer_draws_known_maps_at_known_pixels_and_keeps_cameras_in_step() {
    let Some(browser) = Browser::start() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mesh = icosphere(1.0, 4);
    let mesh_path = dir.path().join("sphere.obj");
    write_obj(&mesh_path, &mesh);
    let (right, left, face) = half_maps(&mesh);
    let maps = [("right", &right), ("left", &left), ("face", &face)].map(|(n, v)| {
        let p = dir.path().join(format!("{n}.npy"));
        meshgaze_export::write_npy(&p, v).unwrap();
        p
    });
    let catalog = Catalog::from_maps(&mesh_path, &maps, false).unwrap();
    let server = start_viewer(catalog, "127.0.0.1:0".parse().unwrap()).unwrap();
    let base = format!("http://{}", server.addr());
    browser.open(&format!("{base}/?maps=0,1&lit=0"));
    browser.js("return meshgaze.ready.then(() => true);");
    // Look along -z with y up: +x is to the right in both views.
    browser.js("meshgaze.setCamera(0, {yaw: 0, pitch: 0}); return true;");
    let size = browser
        .js("const c = document.getElementById('canvas'); return [c.clientWidth, c.clientHeight];");
    let (w, h) = (size[0].as_f64().unwrap(), size[1].as_f64().unwrap());
    let shot = browser.screenshot("halves");
    eprintln!("screenshot: {}", shot.display());
    // Two views side by side; each view's centre is the sphere's centre.
    let centre = |view: f64| (w / 4.0 + view * w / 2.0, h / 2.0);
    let r = 0.2 * h; // well inside the projected sphere, away from the x = 0 seam
    for view in [0.0, 1.0] {
        let (cx, cy) = centre(view);
        let (on_right, on_left) = if view == 0.0 {
            (RED, BLUE)
        } else {
            (BLUE, RED)
        };
        close(browser.pixel(cx + r, cy), on_right, "right half");
        close(browser.pixel(cx - r, cy), on_left, "left half");
        close(browser.pixel(cx, 6.0), WHITE, "background above the sphere");
    }
    // Dragging the first view turns both cameras by the same angle.
    let before = browser.js("return meshgaze.cameras();");
    let rect = browser.js(
        "const r = document.getElementById('canvas').getBoundingClientRect(); \
         return [r.left, r.top];",
    );
    let (left, top) = (rect[0].as_f64().unwrap(), rect[1].as_f64().unwrap());
    let (cx, cy) = centre(0.0);
    browser.drag(
        (cx + left) as i64,
        (cy + top) as i64,
        (std::f64::consts::PI * 100.0) as i64,
    );
    let after = browser.js("return meshgaze.cameras();");
    let yaw = |v: &Value, i: usize| v[i]["yaw"].as_f64().unwrap();
    assert!(
        (yaw(&after, 0) - yaw(&before, 0)).abs() > 2.5,
        "the drag turned view 0: {before} -> {after}"
    );
    assert_eq!(after[0], after[1], "view 1 follows view 0");
    // Half a turn: the halves swap sides in both views.
    let (cx0, cy0) = centre(0.0);
    let (cx1, _) = centre(1.0);
    close(
        browser.pixel(cx0 + r, cy0),
        BLUE,
        "view 0 after half a turn",
    );
    close(browser.pixel(cx1 + r, cy0), RED, "view 1 after half a turn");
    browser.screenshot("halves-turned");
    // Per-face display of the per-face map, with the sync off: a drag moves one view only.
    browser.open(&format!("{base}/?maps=2,0&lit=0&face=1&sync=0"));
    browser.js("return meshgaze.ready.then(() => true);");
    browser.js(
        "meshgaze.setCamera(0, {yaw: 0, pitch: 0}); meshgaze.setCamera(1, {yaw: 0, pitch: 0}); \
         return true;",
    );
    close(browser.pixel(cx0 + r, cy0), RED, "per-face map, right");
    close(browser.pixel(cx0 - r, cy0), BLUE, "per-face map, left");
    browser.drag((cx0 + left) as i64, (cy0 + top) as i64, 100);
    let cams = browser.js("return meshgaze.cameras();");
    assert!(
        (yaw(&cams, 0) - yaw(&cams, 1)).abs() > 0.5,
        "unsynced: {cams}"
    );
    // Shading on: the mesh is still drawn, darker towards the rim.
    browser.js("document.getElementById('lit').click(); return true;");
    let shaded = browser.pixel(cx1 + r, cy0);
    assert!(
        shaded != WHITE && shaded[0] > shaded[2],
        "lit red centre: {shaded:?}"
    );
    browser.screenshot("per-face-shaded");
}

/// The 1 M-face case: igea_loop1 where `../shared/meshes` has it, else a 1.3 M-face icosphere.
#[test]
fn a_million_face_mesh_loads_and_orbits() {
    let Some(browser) = Browser::start() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let shared =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes/gt900k/igea_loop1.ply");
    let (mesh_path, z) = if shared.is_file() {
        let (m, _) = meshgaze_mesh::io::load(&shared, &Default::default()).unwrap();
        (
            shared.clone(),
            m.positions.iter().map(|p| p.y).collect::<Vec<f32>>(),
        )
    } else {
        eprintln!(
            "{} not found: a procedural icosphere instead",
            shared.display()
        );
        let m = icosphere(1.0, 8);
        let p = dir.path().join("sphere.obj");
        write_obj(&p, &m);
        (p, m.positions.iter().map(|p| p.y).collect())
    };
    let (lo, hi) = z
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let map: Vec<f32> = z.iter().map(|v| (v - lo) / (hi - lo)).collect();
    let map_path = dir.path().join("height.npy");
    meshgaze_export::write_npy(&map_path, &map).unwrap();
    let catalog = Catalog::from_maps(&mesh_path, &[map_path], false).unwrap();
    let server = start_viewer(catalog, "127.0.0.1:0".parse().unwrap()).unwrap();
    // Load the mesh on the server first, so the page's time is transfer, parsing and upload.
    let t0 = Instant::now();
    let info = request(server.addr(), "GET", "/api/meshes/0", None).json();
    let server_s = t0.elapsed().as_secs_f64();
    let faces = info["faces"].as_u64().unwrap();
    assert!(faces > 1_000_000, "{info}");
    let t0 = Instant::now();
    browser.open(&format!("http://{}/?maps=0", server.addr()));
    browser.js("return meshgaze.ready.then(() => true);");
    let page_s = t0.elapsed().as_secs_f64();
    let load_ms = browser.js("return meshgaze.loadMs;").as_f64().unwrap();
    eprintln!("loaded in {page_s:.2} s");
    let bench = |script: &str| browser.js(script).as_f64().unwrap();
    let frame_ms = bench("return meshgaze.benchOrbit(5);");
    let moving_ms = bench("return meshgaze.benchOrbit(20, true);");
    let face_ms = bench(
        "document.getElementById('per-face').click(); meshgaze.benchOrbit(1); \
         return meshgaze.benchOrbit(3);",
    );
    let shot = browser.screenshot("million");
    eprintln!(
        "{}: {faces} faces; server load {server_s:.2} s; page open to first frame {page_s:.2} s \
         (fetch + upload + first frame {load_ms:.0} ms); ms per frame: {frame_ms:.1} per vertex, \
         {moving_ms:.1} while moving, {face_ms:.1} per face; {}",
        mesh_path.display(),
        shot.display()
    );
    let centre = browser.js("const c = document.getElementById('canvas'); \
         return meshgaze.pixel(c.clientWidth / 2, c.clientHeight / 2);");
    assert_ne!(
        centre,
        json!([255, 255, 255, 255]),
        "the mesh covers the centre"
    );
    assert!(frame_ms.is_finite() && frame_ms > 0.0);
    assert!(
        moving_ms < frame_ms,
        "the coarse frames while moving are faster"
    );
}

/// The textured bunny of `../shared/meshes`: its MTL's image is found and drawn through its UVs.
#[test]
fn a_textured_obj_shows_its_texture() {
    let obj = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/meshes/lt100k/bunny10k_textured/bunny10k_textured.obj");
    if !obj.is_file() {
        eprintln!("skipping: {} not found", obj.display());
        return;
    }
    let Some(browser) = Browser::start() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (m, _) = meshgaze_mesh::io::load(&obj, &Default::default()).unwrap();
    let map_path = dir.path().join("zero.npy");
    meshgaze_export::write_npy(&map_path, &vec![0.0f32; m.positions.len()]).unwrap();
    let catalog = Catalog::from_maps(&obj, &[map_path], false).unwrap();
    assert!(catalog.meshes[0].texture.is_some(), "map_Kd found");
    let server = start_viewer(catalog, "127.0.0.1:0".parse().unwrap()).unwrap();
    browser.open(&format!("http://{}/?maps=0&lit=0", server.addr()));
    browser.js("return meshgaze.ready.then(() => true);");
    let count = "return meshgaze.countOther([[255, 255, 255], [0, 0, 128]]);";
    // The all-zero map is jet's dark blue wherever the mesh is; the texture is not.
    let before = browser.js(count).as_u64().unwrap();
    assert!(!browser
        .js("return document.getElementById('texture').disabled;")
        .as_bool()
        .unwrap());
    browser.js("document.getElementById('texture').click(); return true;");
    let after = browser.js(count).as_u64().unwrap();
    browser.screenshot("textured");
    assert!(
        // Before: only the antialiased rim blends blue with white.
        after > 10 * before && after > 5000,
        "texture pixels: {before} -> {after}"
    );
}

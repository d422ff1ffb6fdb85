//! `meshgaze render` end to end: a PNG of the right size, figures from several maps, and bad
//! input that names the file and writes nothing.

use std::path::{Path, PathBuf};

use meshgaze_export::write_npy;
use meshgaze_mesh::procedural;

mod common;
use common::{listing, meshgaze, s, stderr};

/// A sphere of radius 0.5 (642 vertices, 1280 faces) as binary PLY.
fn sphere_ply(dir: &Path) -> PathBuf {
    common::sphere_ply(dir, 3)
}

/// PNG width and height from its IHDR chunk.
fn png_size(path: &Path) -> (u32, u32) {
    let bytes = std::fs::read(path).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    (be(16), be(20))
}

#[test]
fn render_writes_a_png_of_the_layout_size() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_ply(tmp.path());
    let m = procedural::icosphere(0.5, 3);
    let map = tmp.path().join("v.npy");
    let values: Vec<f32> = m.positions.iter().map(|p| p.x + 0.5).collect();
    write_npy(&map, &values).unwrap();
    let out = tmp.path().join("figs").join("v.png");
    let o = meshgaze(&[
        "render",
        "--mesh",
        s(&mesh),
        "--map",
        s(&map),
        "--views",
        "3",
        "--size",
        "64",
        "--out",
        s(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let params = meshgaze_render::RenderParams {
        views: 3,
        size: 64,
        ..Default::default()
    };
    let layout = meshgaze_render::Layout::new(&params, 1, false);
    assert_eq!(png_size(&out), (layout.width, layout.height));
    assert!(layout.width > 3 * 64);

    // Two maps with titles (one per face), no colour bar: two titled rows of 2 views.
    let faces = tmp.path().join("f.npy");
    write_npy(&faces, &vec![0.25f32; m.face_count()]).unwrap();
    let fig = tmp.path().join("fig.png");
    let o = meshgaze(&[
        "render",
        "--mesh",
        s(&mesh),
        "--map",
        s(&map),
        "--map",
        s(&faces),
        "--title",
        "truth",
        "--title",
        "per face",
        "--views",
        "2",
        "--size",
        "48",
        "--up",
        "z",
        "--colormap",
        "viridis",
        "--gamma",
        "1",
        "--no-colorbar",
        "--out",
        s(&fig),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let params = meshgaze_render::RenderParams {
        views: 2,
        size: 48,
        colorbar: false,
        ..Default::default()
    };
    let layout = meshgaze_render::Layout::new(&params, 2, true);
    assert_eq!(png_size(&fig), (2 * 48, 2 * (48 + layout.title_height)));
}

#[test]
fn a_map_of_the_wrong_length_fails_naming_the_file_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let mesh = sphere_ply(tmp.path());
    let good = tmp.path().join("good.npy");
    write_npy(&good, &vec![0.5f32; 642]).unwrap();
    let bad = tmp.path().join("short.npy");
    write_npy(&bad, &[0.5f32; 100]).unwrap();
    let out = tmp.path().join("out.png");
    let before = listing(tmp.path());
    let o = meshgaze(&[
        "render",
        "--mesh",
        s(&mesh),
        "--map",
        s(&good),
        "--map",
        s(&bad),
        "--size",
        "32",
        "--out",
        s(&out),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("short.npy") && e.contains("100 values"), "{e}");
    assert!(
        e.contains("642 vertices") && e.contains("1280 faces"),
        "{e}"
    );
    assert!(!out.exists());
    assert_eq!(listing(tmp.path()), before);

    // A file that is not .npy, and titles that do not match the maps.
    std::fs::write(&bad, b"not an array").unwrap();
    let o = meshgaze(&[
        "render",
        "--mesh",
        s(&mesh),
        "--map",
        s(&bad),
        "--out",
        s(&out),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("short.npy"),
        "{}",
        stderr(&o)
    );
    let o = meshgaze(&[
        "render",
        "--mesh",
        s(&mesh),
        "--map",
        s(&good),
        "--title",
        "a",
        "--title",
        "b",
        "--out",
        s(&out),
    ]);
    assert!(
        !o.status.success() && stderr(&o).contains("--title"),
        "{}",
        stderr(&o)
    );
    assert!(!out.exists());
}

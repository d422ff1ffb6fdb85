//! Rendered pixels against what the scene must look like: colour at the centre, background at
//! the corners, the nearest surface winning, left and right the right way round, the colour bar's
//! ends, the figure's size, and bad maps refused.

use glam::{Quat, Vec3};
use meshgaze_mesh::{procedural, Mesh};
use meshgaze_render::{
    check_map, figure, render_map, save_png, Colormap, Layout, MapKind, RenderError, RenderParams,
    Renderer, Rgb, RgbImage, UpAxis,
};

const WHITE: [u8; 3] = [255, 255, 255];

fn small(views: u32) -> RenderParams {
    RenderParams {
        views,
        size: 96,
        ..RenderParams::default()
    }
}

/// One view from the front (y up: from +z), level with the centre.
fn front(size: u32) -> RenderParams {
    RenderParams {
        views: 1,
        size,
        elevation_deg: 0.0,
        colorbar: false,
        ..RenderParams::default()
    }
}

fn px(img: &RgbImage, x: u32, y: u32) -> [u8; 3] {
    img.get_pixel(x, y).0
}

fn reddish([r, g, b]: [u8; 3]) -> bool {
    r > 60 && r > 2 * g.max(b)
}

fn bluish([r, g, b]: [u8; 3]) -> bool {
    b > 60 && b > 2 * r.max(g)
}

#[test]
fn constant_red_sphere_is_red_in_the_middle_and_background_at_the_corners() {
    let sphere = procedural::icosphere(1.0, 4);
    let ones = vec![1.0f32; sphere.vertex_count()];
    let params = small(4);
    let img = render_map(&sphere, &ones, &params).unwrap();
    let layout = Layout::new(&params, 1, false);
    let top = Colormap::Jet.rgb8(1.0);
    for view in 0..4 {
        let r = layout.view(0, view);
        let c = px(&img, r.x + r.width / 2, r.y + r.height / 2);
        assert!(reddish(c), "view {view}: {c:?}");
        // Facing the head-light the colour is the colormap's, unshaded.
        assert!(
            c.iter().zip(top).all(|(&a, b)| a.abs_diff(b) <= 2),
            "{c:?} vs {top:?}"
        );
        for (x, y) in [
            (r.x, r.y),
            (r.x + r.width - 1, r.y),
            (r.x, r.y + r.height - 1),
            (r.x + r.width - 1, r.y + r.height - 1),
        ] {
            assert_eq!(px(&img, x, y), WHITE, "view {view} corner {x} {y}");
        }
    }
}

/// Two 1 x 1 plates facing +z, `gap` apart: the upper (z = 0) valued 1, the lower 0, per face.
fn plates(lower_first: bool) -> (Mesh, Vec<f32>) {
    let upper = procedural::grid_plane(1.0, 6);
    let lower =
        procedural::grid_plane(1.0, 6).transformed(1.0, Quat::IDENTITY, Vec3::new(0.0, 0.0, -0.1));
    let (first, second, v_first) = if lower_first {
        (lower, upper, 0.0)
    } else {
        (upper, lower, 1.0)
    };
    let mut m = first.clone();
    m.append(&second);
    let mut values = vec![v_first; first.face_count()];
    values.extend(vec![1.0 - v_first; second.face_count()]);
    (m, values)
}

#[test]
fn z_buffer_shows_only_the_front_plate_whatever_the_face_order() {
    for lower_first in [false, true] {
        let (m, values) = plates(lower_first);
        let r = Renderer::new(&m).unwrap();
        // From +z the upper (red) plate is in front; from -z the lower (blue) one.
        for (azimuth, want_red) in [(0.0, true), (180.0, false)] {
            let params = RenderParams {
                azimuth_deg: azimuth,
                ..front(80)
            };
            let img = &r.views(&values, &params).unwrap()[0];
            // The plates fill the middle of the view; check a central square.
            for y in 25..55 {
                for x in 25..55 {
                    let c = px(img, x, y);
                    let ok = if want_red { reddish(c) } else { bluish(c) };
                    assert!(
                        ok,
                        "lower_first {lower_first}, azimuth {azimuth}: {c:?} at {x} {y}"
                    );
                }
            }
        }
    }
}

/// 1 on the `axis > 0` half of a sphere, 0 elsewhere.
fn half_map(mesh: &Mesh, axis: Vec3) -> Vec<f32> {
    mesh.positions
        .iter()
        .map(|p| if p.dot(axis) > 0.0 { 1.0 } else { 0.0 })
        .collect()
}

#[test]
fn plus_x_half_is_on_the_right_in_the_front_view() {
    let sphere = procedural::icosphere(1.0, 4);
    let map = half_map(&sphere, Vec3::X);
    for up in [UpAxis::Y, UpAxis::Z] {
        let params = RenderParams { up, ..front(100) };
        let img = &Renderer::new(&sphere)
            .unwrap()
            .views(&map, &params)
            .unwrap()[0];
        let (right, left) = (px(img, 75, 50), px(img, 25, 50));
        assert!(reddish(right), "{up:?}: right {right:?}");
        assert!(bluish(left), "{up:?}: left {left:?}");
        // Up is up: the top of the image is the up axis side (a map on +up shows at the top).
        let (u, _, _) = meshgaze_render::orbit_axes(up);
        let up_map = half_map(&sphere, u);
        let img = &Renderer::new(&sphere)
            .unwrap()
            .views(&up_map, &params)
            .unwrap()[0];
        assert!(
            reddish(px(img, 50, 25)) && bluish(px(img, 50, 75)),
            "{up:?}"
        );
    }
}

#[test]
fn second_of_four_views_looks_from_plus_x() {
    // Seen from +x with y up, +z is on the left.
    let sphere = procedural::icosphere(1.0, 4);
    let map = half_map(&sphere, Vec3::Z);
    let params = RenderParams {
        views: 4,
        ..front(100)
    };
    let views = Renderer::new(&sphere)
        .unwrap()
        .views(&map, &params)
        .unwrap();
    assert_eq!(views.len(), 4);
    assert!(reddish(px(&views[1], 25, 50)) && bluish(px(&views[1], 75, 50)));
    // The front view sees the +z half face-on: red in the middle.
    assert!(reddish(px(&views[0], 50, 50)));
    // The back view sees the -z half.
    assert!(bluish(px(&views[2], 50, 50)));
}

#[test]
fn colour_bar_ends_are_the_colormap_at_one_and_zero() {
    let sphere = procedural::icosphere(1.0, 3);
    let map = half_map(&sphere, Vec3::X);
    for (colormap, gamma) in [(Colormap::Jet, 0.5), (Colormap::Viridis, 1.0)] {
        let params = RenderParams {
            colormap,
            gamma,
            ..small(2)
        };
        let img = render_map(&sphere, &map, &params).unwrap();
        let layout = Layout::new(&params, 1, false);
        let bar = layout.colorbar.unwrap();
        let x = bar.x + bar.width / 2;
        assert_eq!(px(&img, x, bar.y), colormap.rgb8(1.0));
        assert_eq!(px(&img, x, bar.y + bar.height - 1), colormap.rgb8(0.0));
        // The middle row shows 0.5 after gamma, as the mesh does.
        let mid = bar.y + (bar.height - 1) / 2;
        let t = 1.0 - (mid - bar.y) as f64 / (bar.height - 1) as f64;
        assert_eq!(px(&img, x, mid), colormap.rgb8(t.powf(gamma)));
        assert_eq!(layout.caption.is_some(), gamma != 1.0);
        // Labels are drawn: dark pixels right of the bar.
        let inked = (bar.x + bar.width + 2..layout.width)
            .flat_map(|x| (0..layout.height).map(move |y| (x, y)))
            .filter(|&(x, y)| px(&img, x, y) == [0, 0, 0])
            .count();
        assert!(inked > 30, "{inked}");
    }
}

#[test]
fn image_sizes_follow_views_size_and_rows() {
    let sphere = procedural::icosphere(1.0, 3);
    let map = vec![0.5f32; sphere.vertex_count()];
    let params = small(3);
    let img = render_map(&sphere, &map, &params).unwrap();
    let layout = Layout::new(&params, 1, false);
    assert_eq!((img.width(), img.height()), (layout.width, layout.height));
    assert!(layout.width > 3 * 96 && layout.height == 96);
    let no_bar = RenderParams {
        colorbar: false,
        ..params.clone()
    };
    let img = render_map(&sphere, &map, &no_bar).unwrap();
    assert_eq!((img.width(), img.height()), (3 * 96, 96));
    let fig = figure(&sphere, &[("a", &map), ("b", &map), ("c", &map)], &params).unwrap();
    let layout = Layout::new(&params, 3, true);
    assert!(layout.title_height > 0);
    assert_eq!(
        (fig.width(), fig.height()),
        (layout.width, 3 * (96 + layout.title_height))
    );
}

#[test]
fn figure_rows_share_cameras_and_carry_their_titles() {
    let sphere = procedural::icosphere(1.0, 3).transformed(2.0, Quat::IDENTITY, Vec3::X);
    let a = half_map(&sphere, Vec3::Y);
    let b = vec![0.25f32; sphere.vertex_count()];
    let params = small(2);
    let fig = figure(&sphere, &[("truth", &a), ("", &b)], &params).unwrap();
    let layout = Layout::new(&params, 2, true);
    // Same silhouette in both rows.
    for view in 0..2 {
        let (r0, r1) = (layout.view(0, view), layout.view(1, view));
        for y in 0..r0.height {
            for x in 0..r0.width {
                let bg0 = px(&fig, r0.x + x, r0.y + y) == WHITE;
                let bg1 = px(&fig, r1.x + x, r1.y + y) == WHITE;
                assert_eq!(bg0, bg1, "view {view} at {x} {y}");
            }
        }
    }
    let ink = |row: u32| {
        let t = layout.title(row);
        (t.y..t.y + t.height)
            .flat_map(|y| (t.x..t.x + t.width).map(move |x| (x, y)))
            .filter(|&(x, y)| px(&fig, x, y) == [0, 0, 0])
            .count()
    };
    assert!(ink(0) > 20);
    assert_eq!(ink(1), 0, "an empty title draws nothing");
}

#[test]
fn per_face_maps_are_flat_and_out_of_range_values_clamp() {
    let sphere = procedural::icosphere(1.0, 3);
    let faces = sphere.face_count();
    assert_eq!(
        check_map(&sphere, &vec![0.0; faces], "m").unwrap(),
        MapKind::PerFace
    );
    let r = Renderer::new(&sphere).unwrap();
    let params = front(64);
    let one = r.views(&vec![1.0; faces], &params).unwrap();
    let two = r.views(&vec![2.0; faces], &params).unwrap();
    assert_eq!(one, two);
    let zero = r.views(&vec![0.0; sphere.vertex_count()], &params).unwrap();
    let neg = r
        .views(&vec![f32::NEG_INFINITY; sphere.vertex_count()], &params)
        .unwrap();
    assert_eq!(zero, neg);
    assert!(bluish(px(&zero[0], 32, 32)));
}

#[test]
fn bad_maps_and_meshes_are_refused_by_name() {
    let sphere = procedural::icosphere(1.0, 2);
    let params = small(1);
    let e = render_map(&sphere, &[0.5; 7], &params).unwrap_err();
    assert!(matches!(e, RenderError::MapLength { len: 7, .. }));
    let msg = e.to_string();
    assert!(
        msg.contains("7 values") && msg.contains("162 vertices") && msg.contains("320 faces"),
        "{msg}"
    );
    let mut nan = vec![0.5f32; sphere.vertex_count()];
    nan[5] = f32::NAN;
    let e = figure(
        &sphere,
        &[("ok", &vec![0.0; 162]), ("truth", &nan)],
        &params,
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("'truth'") && e.to_string().contains("value 5 is NaN"),
        "{e}"
    );
    assert!(matches!(
        figure(&sphere, &[], &params),
        Err(RenderError::NoMaps)
    ));
    let e = check_map(&sphere, &[1.0], "maps/x.npy")
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("maps/x.npy: "), "{e}");
    assert!(matches!(
        Renderer::new(&Mesh::default()),
        Err(RenderError::Mesh(_))
    ));
    let mut broken = sphere.clone();
    broken.faces.push([0, 1, 999]);
    assert!(Renderer::new(&broken)
        .unwrap_err()
        .to_string()
        .contains("out of range"));
    let zeros = vec![0.0f32; 162];
    let many: Vec<(&str, &[f32])> = vec![("", &zeros[..]); 300];
    let e = figure(&sphere, &many, &params).unwrap_err();
    assert!(e.to_string().contains("too large"), "{e}");
    let huge = RenderParams {
        size: 4096,
        supersample: 4,
        ..params.clone()
    };
    assert!(render_map(&sphere, &zeros, &huge)
        .unwrap_err()
        .to_string()
        .contains("supersample"));
    let bad = RenderParams { size: 5, ..params };
    assert!(matches!(
        render_map(&sphere, &vec![0.0; 162], &bad),
        Err(RenderError::Params(_))
    ));
}

#[test]
fn open_meshes_are_lit_from_behind_too() {
    let plane = procedural::grid_plane(1.0, 4);
    let map = vec![1.0f32; plane.vertex_count()];
    let r = Renderer::new(&plane).unwrap();
    let front_view = r.views(&map, &front(64)).unwrap();
    let back = RenderParams {
        azimuth_deg: 180.0,
        ..front(64)
    };
    let back_view = r.views(&map, &back).unwrap();
    let (a, b) = (px(&front_view[0], 32, 32), px(&back_view[0], 32, 32));
    assert!(reddish(a) && a == b, "{a:?} {b:?}");
}

#[test]
fn supersampling_averages_blocks_of_a_double_size_render() {
    let sphere = procedural::icosphere(1.0, 3);
    let map = half_map(&sphere, Vec3::X);
    let r = Renderer::new(&sphere).unwrap();
    let fine = &r
        .views(
            &map,
            &RenderParams {
                supersample: 1,
                ..front(128)
            },
        )
        .unwrap()[0];
    let coarse = &r
        .views(
            &map,
            &RenderParams {
                supersample: 2,
                ..front(64)
            },
        )
        .unwrap()[0];
    let mut partial = 0;
    for y in 0..64 {
        for x in 0..64 {
            let block =
                [(0, 0), (1, 0), (0, 1), (1, 1)].map(|(dx, dy)| px(fine, 2 * x + dx, 2 * y + dy));
            let c = px(coarse, x, y);
            for k in 0..3 {
                let mean = block.iter().map(|p| p[k] as f32).sum::<f32>() / 4.0;
                assert!(
                    (c[k] as f32 - mean).abs() <= 1.0,
                    "{x} {y}: {c:?} vs {block:?}"
                );
            }
            let covered = block.iter().filter(|p| **p != WHITE).count();
            partial += (covered == 1 || covered == 2 || covered == 3) as usize;
        }
    }
    assert!(partial > 20, "anti-aliased edge pixels: {partial}");
}

#[test]
fn same_pixels_on_one_thread_and_many() {
    let sphere = procedural::demo_scene();
    let map: Vec<f32> = sphere.positions.iter().map(|p| p.x + 0.5).collect();
    let params = small(2);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap()
        .install(|| render_map(&sphere, &map, &params).unwrap());
    let many = rayon::ThreadPoolBuilder::new()
        .num_threads(3)
        .build()
        .unwrap()
        .install(|| render_map(&sphere, &map, &params).unwrap());
    assert!(one == many);
}

#[test]
fn save_png_round_trips_and_leaves_no_temporary_file() {
    let sphere = procedural::icosphere(1.0, 2);
    let map = half_map(&sphere, Vec3::X);
    let img = render_map(&sphere, &map, &small(2)).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("sub").join("map.png");
    save_png(&path, &img).unwrap();
    let back = image::open(&path).unwrap().to_rgb8();
    assert_eq!(back, img);
    let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("map.png")]);
    // A dark background gets white labels.
    let dark = RenderParams {
        background: [0, 0, 0],
        ..small(1)
    };
    let img = render_map(&sphere, &map, &dark).unwrap();
    assert!(img.pixels().any(|p| *p == Rgb([255, 255, 255])));
}

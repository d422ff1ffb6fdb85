//! The viewer over real HTTP on 127.0.0.1: the catalog, the binary endpoints byte for byte, and
//! every way out of the served folders refused.

mod support;

use std::net::SocketAddr;
use std::path::Path;

use meshgaze_mesh::procedural::icosphere;
use meshgaze_web::{start_viewer, Catalog, Server};
use support::{f32s, get, u32s, write_obj, write_run};

const SECRET: &[u8] = b"do not serve me";

struct Fixture {
    _dir: tempfile::TempDir,
    server: Server,
    mesh: meshgaze_mesh::Mesh,
    vertex: Vec<f32>,
    face: Vec<f32>,
}

impl Fixture {
    fn addr(&self) -> SocketAddr {
        self.server.addr()
    }
}

/// `runs/single` (a `diffuse` folder), `runs/compare` (a `run --compare` folder whose mesh is
/// named by `hits_vcs/summary.json`), a map and a folder symlinked out of the tree, and a
/// secret beside `runs/`.
fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let mesh = icosphere(1.0, 2);
    let mesh_path = dir.path().join("sphere.obj");
    write_obj(&mesh_path, &mesh);
    let (nv, nf) = (mesh.positions.len(), mesh.faces.len());
    let vertex: Vec<f32> = (0..nv).map(|i| i as f32 / nv as f32).collect();
    let face: Vec<f32> = (0..nf).map(|i| 1.0 - i as f32 / nf as f32).collect();
    let runs = dir.path().join("runs");
    write_run(&runs.join("single"), &mesh_path, &mesh, &vertex, &face);
    let compare = runs.join("compare");
    write_run(&compare.join("vcs_hcd"), &mesh_path, &mesh, &face, &vertex);
    // Inside a compare run the pipeline folders leave the mesh to the sampling summary.
    let s = serde_json::json!({"faces": nf, "vertices": nv, "diffusion": {"method": "euclidean"}});
    std::fs::write(compare.join("vcs_hcd/summary.json"), s.to_string()).unwrap();
    std::fs::create_dir_all(compare.join("hits_vcs")).unwrap();
    let hits = serde_json::json!({"mesh": {"path": mesh_path}, "params": {"strategy": "vcs"}});
    std::fs::write(compare.join("hits_vcs/summary.json"), hits.to_string()).unwrap();
    // A study ablation: the mesh named by meshes/<name>.json, maps per truth definition.
    let ablation = runs.join("ablation");
    std::fs::create_dir_all(ablation.join("meshes")).unwrap();
    std::fs::create_dir_all(ablation.join("maps/sphere/smooth_0.02")).unwrap();
    std::fs::write(ablation.join("params.json"), r#"{"seed": 7}"#).unwrap();
    let m = serde_json::json!({"name": "sphere", "mesh": mesh_path, "vertices": nv, "faces": nf});
    std::fs::write(ablation.join("meshes/sphere.json"), m.to_string()).unwrap();
    for name in ["vcs_hcd", "truth"] {
        let p = ablation.join(format!("maps/sphere/smooth_0.02/{name}.npy"));
        meshgaze_export::write_npy(&p, &vertex).unwrap();
    }
    // A predictor's map (`meshgaze predict`): the predictor instead of a diffusion.
    let predicted = runs.join("predicted");
    write_run(&predicted, &mesh_path, &mesh, &vertex, &face);
    let p = serde_json::json!({"mesh": {"path": mesh_path}, "predictor": "lee2005",
        "lee2005": {"epsilon": 0.003, "scales": [2, 3, 4, 5, 6]}, "seed": 0});
    std::fs::write(predicted.join("summary.json"), p.to_string()).unwrap();
    std::fs::write(dir.path().join("secret.txt"), SECRET).unwrap();
    meshgaze_export::write_npy(&dir.path().join("outside.npy"), &vertex).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::symlink;
        symlink(dir.path().join("secret.txt"), runs.join("single/leak.txt")).unwrap();
        symlink(dir.path(), runs.join("single/up")).unwrap();
        // A run whose map is a symlink out of the tree: listed without that map.
        let linked = runs.join("linked");
        write_run(&linked, &mesh_path, &mesh, &vertex, &face);
        std::fs::remove_file(linked.join("vertex_saliency.npy")).unwrap();
        symlink(
            dir.path().join("outside.npy"),
            linked.join("vertex_saliency.npy"),
        )
        .unwrap();
    }
    let catalog = Catalog::scan(&[runs]).unwrap();
    let server = start_viewer(catalog, "127.0.0.1:0".parse().unwrap()).unwrap();
    Fixture {
        _dir: dir,
        server,
        mesh,
        vertex,
        face,
    }
}

fn run_id(catalog: &serde_json::Value, name: &str) -> usize {
    catalog["runs"]
        .as_array()
        .unwrap()
        .iter()
        .position(|r| r["name"] == name)
        .unwrap_or_else(|| panic!("no run {name} in {catalog}"))
}

fn map_of(catalog: &serde_json::Value, run: usize, name: &str) -> usize {
    catalog["runs"][run]["maps"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_u64().unwrap() as usize)
        .find(|&m| catalog["maps"][m]["name"] == name)
        .unwrap_or_else(|| panic!("run {run} has no map {name}"))
}

#[test]
fn runs_are_listed_with_their_parameters_and_one_shared_mesh() {
    let f = fixture();
    let c = get(f.addr(), "/api/catalog").json();
    let names: Vec<&str> = c["runs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["name"].as_str().unwrap())
        .collect();
    assert_eq!(names.len(), if cfg!(unix) { 5 } else { 4 }, "{names:?}");
    for n in ["runs/single", "runs/compare/vcs_hcd", "runs/predicted"] {
        assert!(names.contains(&n), "{n} missing from {names:?}");
    }
    assert_eq!(c["meshes"].as_array().unwrap().len(), 1, "one mesh, shared");
    let single = run_id(&c, "runs/single");
    assert_eq!(c["runs"][single]["params"]["diffusion"]["method"], "hcd");
    let predicted = run_id(&c, "runs/predicted");
    assert_eq!(c["runs"][predicted]["params"]["predictor"], "lee2005");
    assert_eq!(c["runs"][predicted]["params"]["lee2005"]["epsilon"], 0.003);
    let compare = run_id(&c, "runs/compare/vcs_hcd");
    assert_eq!(c["runs"][compare]["params"]["sampling"]["strategy"], "vcs");
    assert_eq!(
        c["runs"][compare]["params"]["diffusion"]["method"],
        "euclidean"
    );
    let study = run_id(&c, "runs/ablation/maps/sphere/smooth_0.02");
    assert_eq!(c["runs"][study]["params"]["truth"], "smooth_0.02");
    assert_eq!(c["runs"][study]["params"]["ablation"]["seed"], 7);
    let first = c["runs"][study]["maps"][0].as_u64().unwrap() as usize;
    assert_eq!(c["maps"][first]["name"], "truth", "the truth first");
    assert_eq!(c["runs"][study]["mesh"], c["runs"][single]["mesh"]);
    if cfg!(unix) {
        let linked = run_id(&c, "runs/linked");
        let maps: Vec<&str> = c["runs"][linked]["maps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| {
                c["maps"][m.as_u64().unwrap() as usize]["name"]
                    .as_str()
                    .unwrap()
            })
            .collect();
        assert_eq!(maps, ["face_saliency"], "the symlinked map is refused");
        let warnings = c["warnings"].to_string();
        assert!(warnings.contains("refused"), "{warnings}");
    }
    let page = get(f.addr(), "/");
    assert_eq!(page.status, 200);
    assert!(page.text().contains("/assets/viewer.js"));
    for a in ["viewer.js", "gl.js", "viewer.css"] {
        assert_eq!(get(f.addr(), &format!("/assets/{a}")).status, 200, "{a}");
    }
}

#[test]
fn geometry_and_maps_are_little_endian_arrays_of_the_right_length_and_values() {
    let f = fixture();
    let c = get(f.addr(), "/api/catalog").json();
    let (nv, nf) = (f.mesh.positions.len(), f.mesh.faces.len());
    let info = get(f.addr(), "/api/meshes/0").json();
    assert_eq!(info["vertices"], nv);
    assert_eq!(info["faces"], nf);
    assert_eq!(info["texture"], false);
    let pos = get(f.addr(), "/api/meshes/0/positions");
    assert_eq!(pos.header("content-type"), Some("application/octet-stream"));
    assert_eq!(pos.body.len(), 12 * nv);
    let want: Vec<f32> = f.mesh.positions.iter().flat_map(|p| p.to_array()).collect();
    assert_eq!(f32s(&pos.body), want);
    let faces = get(f.addr(), "/api/meshes/0/faces");
    assert_eq!(faces.body.len(), 12 * nf);
    // The icosphere is already outward: orientation keeps every face as written.
    let want: Vec<u32> = f.mesh.faces.iter().flatten().copied().collect();
    assert_eq!(u32s(&faces.body), want);
    assert_eq!(get(f.addr(), "/api/meshes/0/uvs").status, 404, "no UVs");
    let single = run_id(&c, "runs/single");
    let v = get(
        f.addr(),
        &format!("/api/maps/{}", map_of(&c, single, "vertex_saliency")),
    );
    assert_eq!(v.header("x-meshgaze-domain"), Some("vertex"));
    assert_eq!(v.body.len(), 4 * nv);
    assert_eq!(f32s(&v.body), f.vertex);
    let fm = get(
        f.addr(),
        &format!("/api/maps/{}", map_of(&c, single, "face_saliency")),
    );
    assert_eq!(fm.header("x-meshgaze-domain"), Some("face"));
    assert_eq!(f32s(&fm.body), f.face);
    let cm = get(f.addr(), "/api/colormaps").json();
    let jet = cm["jet"].as_array().unwrap();
    assert_eq!(jet.len(), 3 * meshgaze_web::viewer::COLORMAP_STOPS);
    // The first and last stops are meshgaze-map's own (MATLAB's jet: dark blue to dark red).
    assert_eq!(&jet[..3], &[0.0, 0.0, 0.5].map(serde_json::Value::from));
    assert_eq!(
        &jet[jet.len() - 3..],
        &[0.5, 0.0, 0.0].map(serde_json::Value::from)
    );
    let single_summary = get(f.addr(), &format!("/files/{single}/summary.json"));
    assert_eq!(single_summary.status, 200);
    assert_eq!(single_summary.json()["diffusion"]["method"], "hcd");
}

#[test]
fn ids_that_name_nothing_and_maps_of_the_wrong_length_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = icosphere(1.0, 1);
    let mesh_path = dir.path().join("m.obj");
    write_obj(&mesh_path, &mesh);
    let bad = dir.path().join("bad.npy");
    meshgaze_export::write_npy(&bad, &[0.5f32; 7]).unwrap();
    let catalog = Catalog::from_maps(&mesh_path, &[bad], false).unwrap();
    let server = start_viewer(catalog, "127.0.0.1:0".parse().unwrap()).unwrap();
    let r = get(server.addr(), "/api/maps/0");
    assert_eq!(r.status, 422);
    assert!(r.text().contains("7 values"), "{}", r.text());
    for path in [
        "/api/maps/1",
        "/api/maps/-1",
        "/api/maps/x",
        "/api/meshes/1/positions",
        "/api/meshes/0/normals",
        "/api/meshes/0/texture",
        "/assets/missing.js",
        // `--mesh` runs have no folder: nothing beside the mesh is served.
        "/files/0/m.obj",
    ] {
        assert_eq!(get(server.addr(), path).status, 404, "{path}");
    }
}

#[test]
fn traversal_absolute_paths_and_symlinks_out_of_the_tree_are_refused() {
    let f = fixture();
    let c = get(f.addr(), "/api/catalog").json();
    let single = run_id(&c, "runs/single");
    let attempts = [
        format!("/files/{single}/../../secret.txt"),
        format!("/files/{single}/..%2f..%2fsecret.txt"),
        format!("/files/{single}/%2e%2e/%2e%2e/secret.txt"),
        format!("/files/{single}/%2E%2E%2F%2E%2E%2Fsecret.txt"),
        format!("/files/{single}/vertex_saliency.npy/../../../secret.txt"),
        format!("/files/{single}//etc/passwd"),
        format!("/files/{single}/%2fetc%2fpasswd"),
        format!("/files/{single}/..%5c..%5csecret.txt"),
        format!("/files/{single}/leak.txt"),
        format!("/files/{single}/up/secret.txt"),
        "/assets/..%2f..%2fCargo.toml".to_string(),
        "/assets/../Cargo.toml".to_string(),
        "/../../secret.txt".to_string(),
        "/files/../../secret.txt".to_string(),
    ];
    for a in &attempts {
        let r = get(f.addr(), a);
        assert!(
            r.status == 403 || r.status == 404 || r.status == 400,
            "{a}: {}",
            r.status
        );
        assert!(
            !r.body.windows(SECRET.len()).any(|w| w == SECRET),
            "{a} leaked"
        );
        assert!(!r.text().contains("root:"), "{a} leaked /etc/passwd");
    }
    if cfg!(unix) {
        assert_eq!(
            get(f.addr(), &format!("/files/{single}/leak.txt")).status,
            403
        );
        assert_eq!(
            get(f.addr(), &format!("/files/{single}/up/secret.txt")).status,
            403
        );
        assert_eq!(
            get(
                f.addr(),
                &format!("/files/{single}/%2e%2e/%2e%2e/secret.txt")
            )
            .status,
            403
        );
    }
}

#[test]
fn a_path_that_is_not_a_folder_or_holds_no_runs_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let e = Catalog::scan(&[dir.path().to_path_buf()]).unwrap_err();
    assert!(e.to_string().contains("no runs found"), "{e}");
    let e = Catalog::scan(&[dir.path().join("nope")]).unwrap_err();
    assert!(e.to_string().contains("not a folder"), "{e}");
    let e = Catalog::from_maps(Path::new("/nonexistent.obj"), &[], false).unwrap_err();
    assert!(e.to_string().contains("no such mesh"), "{e}");
}

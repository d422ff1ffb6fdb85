//! Loading the real meshes of `../shared/meshes` gives bit for bit what it gave before the
//! loaders were rewritten for speed: the loaded mesh and load report (with and without
//! welding), the topology, the orientation and its report. The digests below were computed with
//! the earlier loaders (commit 275e739). Skips when the folder is absent.
//!
//! `MESH_DIGEST_DIR=<dir>` prints the digests of every mesh under `<dir>` instead of checking,
//! to compare two builds on other files.

use std::path::{Path, PathBuf};

use meshgaze_mesh::io::{self, LoadOptions};
use meshgaze_mesh::{LoadReport, Mesh, PreparedMesh};

/// Digests recorded with the earlier loaders: (file under `../shared/meshes`, load, welded load,
/// prepared mesh).
const EXPECTED: &[(&str, &str)] = &[
    (
        "100k_200k/ogre.ply",
        "70fb999815532b02 16b73c369928d139 29e9cd22a2f1256f",
    ),
    (
        "200k_300k/dragon_res2.ply",
        "614ae4f4b8c40c81 614ae4f4b8c40c81 bf64cdd194565dec",
    ),
    (
        "200k_300k/igea.ply",
        "87de427e6b63c561 87de427e6b63c561 b2b602f5fbbf9f3d",
    ),
    (
        "300k_600k/S1_pial_lh.ply",
        "7fb5f8de7d2e820f 7fb5f8de7d2e820f bbeb324dd0c9972b",
    ),
    (
        "600k_900k/dragon_vrip.ply",
        "dc623b6eb997eb73 ef66d6de21016422 e560f61909aa1320",
    ),
    (
        "gt900k/igea_loop1.ply",
        "bc8f473f91026c2e bc8f473f91026c2e 786c4ba3ebc4a3bb",
    ),
    (
        "lt100k/armadillo_29k.ply",
        "4febec3fadc030ee 4febec3fadc030ee 6337cff6d6d02c4b",
    ),
    (
        "lt100k/bunny10k_textured/bunny10k_textured.obj",
        "c1acb352878635f1 c1acb352878635f1 6ef443233e8ea133",
    ),
    (
        "lt100k/lilium.ply",
        "d3ee39fec4835eff d3ee39fec4835eff 7e04989753b7dad6",
    ),
    (
        "lt100k/spot/spot.obj",
        "91c41f03319c52c9 91c41f03319c52c9 124b4b0ffcab12b7",
    ),
    (
        "lt100k/stanford_bunny.ply",
        "44d084441473a9f8 44d084441473a9f8 9faa42b7219c13e3",
    ),
];

/// Weld tolerance of the welded load (a fraction of the AABB diagonal).
const WELD_TOLERANCE: f32 = 1e-6;

/// A 64-bit multiply-xorshift hash of a stream of words (exact: any changed bit changes it
/// with overwhelming probability).
struct Digest(u64);

impl Digest {
    fn new() -> Self {
        Digest(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, w: u64) {
        self.0 = (self.0 ^ w).wrapping_mul(0x0000_0100_0000_01b3);
        self.0 ^= self.0 >> 29;
    }
    fn u32s(&mut self, values: impl IntoIterator<Item = u32>) {
        let mut n = 0u64;
        for v in values {
            self.word(u64::from(v));
            n += 1;
        }
        self.word(n);
    }
    fn f32s(&mut self, values: impl IntoIterator<Item = f32>) {
        self.u32s(values.into_iter().map(f32::to_bits));
    }
    fn text(&mut self, s: &str) {
        self.u32s(s.bytes().map(u32::from));
    }
}

fn mesh_digest(d: &mut Digest, m: &Mesh) {
    d.f32s(m.positions.iter().flat_map(|p| p.to_array()));
    d.u32s(m.faces.iter().flatten().copied());
    d.word(m.vertex_colors.is_some() as u64);
    d.f32s(m.vertex_colors.iter().flatten().flatten().copied());
    d.word(m.uvs.is_some() as u64);
    d.f32s(m.uvs.iter().flatten().flatten().copied());
    d.word(m.vertex_quality.is_some() as u64);
    d.f32s(m.vertex_quality.iter().flatten().copied());
}

fn report_digest(d: &mut Digest, r: &LoadReport) {
    let mut r = r.clone();
    // The path is how the file was named, not what was read.
    r.path = PathBuf::new();
    d.word(r.source_face.is_some() as u64);
    d.u32s(r.source_face.take().into_iter().flatten());
    d.text(&format!("{r:?}"));
}

fn load_digest(path: &Path, options: &LoadOptions) -> String {
    let mut d = Digest::new();
    match io::load(path, options) {
        Ok((mesh, report)) => {
            mesh_digest(&mut d, &mesh);
            report_digest(&mut d, &report);
        }
        Err(e) => d.text(&e.to_string()),
    }
    format!("{:016x}", d.0)
}

fn prepared_digest(path: &Path) -> String {
    let mut d = Digest::new();
    match PreparedMesh::open(path, &LoadOptions::default()) {
        Ok(p) => {
            mesh_digest(&mut d, &p.mesh);
            report_digest(&mut d, &p.report.load);
            let t = &p.topology;
            d.u32s(t.face_neighbors.offsets.iter().copied());
            d.u32s(
                t.face_neighbors
                    .items
                    .iter()
                    .flat_map(|n| [n.face, n.edge[0], n.edge[1]]),
            );
            for csr in [&t.vertex_faces, &t.vertex_neighbors] {
                d.u32s(csr.offsets.iter().copied());
                d.u32s(csr.items.iter().copied());
            }
            d.u32s(t.face_component.iter().copied());
            d.text(&format!(
                "{:?} {:?} {:?} {:?} {}",
                t.stats,
                p.report.topology,
                p.report.orientation,
                p.normalization,
                p.report.aabb_diagonal
            ));
            d.text(&p.report.hash);
        }
        Err(e) => d.text(&e.to_string()),
    }
    format!("{:016x}", d.0)
}

/// The three digests of `path`, space-separated.
fn digests(path: &Path) -> String {
    let welded = LoadOptions {
        weld_tolerance: Some(WELD_TOLERANCE),
        ..LoadOptions::default()
    };
    format!(
        "{} {} {}",
        load_digest(path, &LoadOptions::default()),
        load_digest(path, &welded),
        prepared_digest(path)
    )
}

/// Mesh files under `dir`, sorted, as paths relative to it.
fn mesh_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if let Some(ext) = p.extension().and_then(|e| e.to_str()) {
                let ext = ext.to_ascii_lowercase();
                if ["obj", "ply", "off", "stl", "gltf", "glb"].contains(&ext.as_str()) {
                    out.push(p.strip_prefix(dir).unwrap_or(&p).to_path_buf());
                }
            }
        }
    }
    out.sort();
    out
}

#[test]
fn real_meshes_load_as_before() {
    if let Some(dir) = std::env::var_os("MESH_DIGEST_DIR") {
        let dir = PathBuf::from(dir);
        for rel in mesh_files(&dir) {
            println!("(\"{}\", \"{}\"),", rel.display(), digests(&dir.join(&rel)));
        }
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes");
    if !root.is_dir() {
        eprintln!("skipping: {} not found", root.display());
        return;
    }
    let files = mesh_files(&root);
    let mut mismatches = Vec::new();
    for rel in &files {
        let name = rel.display().to_string();
        let got = digests(&root.join(rel));
        match EXPECTED.iter().find(|(f, _)| *f == name) {
            Some((_, want)) if *want == got => {}
            Some((_, want)) => mismatches.push(format!("{name}: {got}, expected {want}")),
            None => mismatches.push(format!("{name}: {got}, not recorded")),
        }
    }
    for (file, _) in EXPECTED {
        if !files.iter().any(|r| r.display().to_string() == *file) {
            mismatches.push(format!("{file}: recorded but not found"));
        }
    }
    assert!(mismatches.is_empty(), "{}", mismatches.join("\n"));
}

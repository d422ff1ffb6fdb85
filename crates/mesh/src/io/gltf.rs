//! glTF 2.0 reader (`.gltf` with external or embedded buffers, and binary `.glb`).
//!
//! Every primitive in `TRIANGLES` mode of every mesh instanced by a node of the default scene
//! (or of the first scene; of all meshes, untransformed, if the file has no scene) is appended
//! in depth-first node order, with the node's world transform applied. A transform with a
//! negative determinant (a mirror) also reverses the winding, so orientation is preserved.
//! Other primitive modes (points, lines, strips, fans) are ignored.
//!
//! Coordinates are kept as stored: glTF is y-up, right-handed, in metres; no axis or unit
//! conversion is done. `COLOR_0` (linear RGB, alpha dropped) and `TEXCOORD_0` are read when
//! present; vertices of primitives lacking them get white and (0, 0). Images are not decoded.

use std::path::Path;

use glam::{Mat4, Vec3};

use super::{io_error, parse_error, report_for, FaceBuilder};
use crate::{LoadReport, Mesh, MeshError};

/// Deepest node hierarchy followed; deeper (or cyclic) hierarchies are a parse error.
const MAX_DEPTH: usize = 256;

/// Reads a glTF or GLB file as stored (not validated; see [`super::load`]).
pub(crate) fn read(path: &Path) -> Result<(Mesh, LoadReport), MeshError> {
    let gltf::Gltf { document, blob } = gltf::Gltf::open(path).map_err(|e| match e {
        gltf::Error::Io(e) => io_error(path, e),
        e => parse_error(path, "document", e.to_string()),
    })?;
    let buffers = gltf::import_buffers(&document, path.parent(), blob)
        .map_err(|e| parse_error(path, "buffers", format!("cannot load a buffer: {e}")))?;

    let mut acc = Accumulator {
        path,
        buffers: &buffers,
        positions: Vec::new(),
        colors: Vec::new(),
        uvs: Vec::new(),
        any_colors: false,
        any_uvs: false,
        faces: FaceBuilder::default(),
    };
    let scene = document
        .default_scene()
        .or_else(|| document.scenes().next());
    match scene {
        Some(scene) => {
            let mut stack: Vec<(gltf::Node, Mat4, usize)> =
                scene.nodes().map(|n| (n, Mat4::IDENTITY, 0)).collect();
            stack.reverse();
            while let Some((node, parent, depth)) = stack.pop() {
                if depth > MAX_DEPTH {
                    return Err(parse_error(
                        path,
                        format!("node {}", node.index()),
                        format!("node hierarchy deeper than {MAX_DEPTH} levels (cyclic?)"),
                    ));
                }
                let world = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
                if let Some(mesh) = node.mesh() {
                    acc.add_mesh(&mesh, world)?;
                }
                let children: Vec<_> = node.children().collect();
                for child in children.into_iter().rev() {
                    stack.push((child, world, depth + 1));
                }
            }
        }
        None => {
            for mesh in document.meshes() {
                acc.add_mesh(&mesh, Mat4::IDENTITY)?;
            }
        }
    }

    let mut report = report_for(path, "gltf");
    let faces = acc.faces.finish(&mut report);
    let mesh = Mesh {
        positions: acc.positions,
        faces,
        vertex_colors: acc.any_colors.then_some(acc.colors),
        uvs: acc.any_uvs.then_some(acc.uvs),
        vertex_quality: None,
    };
    Ok((mesh, report))
}

/// The merged mesh being built from the primitives.
struct Accumulator<'a> {
    path: &'a Path,
    buffers: &'a [gltf::buffer::Data],
    positions: Vec<Vec3>,
    colors: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    any_colors: bool,
    any_uvs: bool,
    faces: FaceBuilder,
}

impl Accumulator<'_> {
    fn add_mesh(&mut self, mesh: &gltf::Mesh, world: Mat4) -> Result<(), MeshError> {
        let mirrored = world.determinant() < 0.0;
        for primitive in mesh.primitives() {
            if primitive.mode() != gltf::mesh::Mode::Triangles {
                continue;
            }
            let at = || format!("mesh {} primitive {}", mesh.index(), primitive.index());
            let buffers = self.buffers;
            let reader = primitive.reader(|b| buffers.get(b.index()).map(|d| d.0.as_slice()));
            let local: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| parse_error(self.path, at(), "no readable POSITION attribute"))?
                .collect();
            let n = local.len();
            let base = self.positions.len();
            let base32 = u32::try_from(base + n)
                .map(|_| base as u32)
                .map_err(|_| parse_error(self.path, at(), "more than 2^32 vertices"))?;
            self.positions.extend(
                local
                    .iter()
                    .map(|&p| world.transform_point3(Vec3::from_array(p))),
            );

            let colors: Option<Vec<[f32; 3]>> =
                reader.read_colors(0).map(|c| c.into_rgb_f32().collect());
            match colors {
                Some(c) if c.len() == n => {
                    if !self.any_colors {
                        self.any_colors = true;
                        self.colors.resize(base, [1.0; 3]);
                    }
                    self.colors.extend(c);
                }
                Some(c) => {
                    return Err(parse_error(
                        self.path,
                        at(),
                        format!("COLOR_0 has {} entries for {n} vertices", c.len()),
                    ))
                }
                None if self.any_colors => self.colors.resize(base + n, [1.0; 3]),
                None => {}
            }
            let uvs: Option<Vec<[f32; 2]>> =
                reader.read_tex_coords(0).map(|t| t.into_f32().collect());
            match uvs {
                Some(t) if t.len() == n => {
                    if !self.any_uvs {
                        self.any_uvs = true;
                        self.uvs.resize(base, [0.0; 2]);
                    }
                    self.uvs.extend(t);
                }
                Some(t) => {
                    return Err(parse_error(
                        self.path,
                        at(),
                        format!("TEXCOORD_0 has {} entries for {n} vertices", t.len()),
                    ))
                }
                None if self.any_uvs => self.uvs.resize(base + n, [0.0; 2]),
                None => {}
            }

            let indices: Vec<u32> = match reader.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..n as u32).collect(),
            };
            if let Some(&bad) = indices.iter().find(|&&i| i as usize >= n) {
                return Err(parse_error(
                    self.path,
                    at(),
                    format!("index {bad} out of range ({n} vertices)"),
                ));
            }
            let first = self.faces.len();
            let mut corners = Vec::with_capacity(3);
            for t in indices.chunks(3) {
                corners.clear();
                corners.extend(t.iter().map(|&i| base32 + i));
                // A trailing incomplete triangle has < 3 corners and is counted as skipped.
                self.faces.push_polygon(&corners);
            }
            if mirrored {
                self.faces.flip_from(first);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::test_util::write;
    use crate::io::{load, LoadOptions};

    /// Binary buffer: 4 positions (unit quad), 4 RGB float colours, u16 indices (0,1,2, 0,2,3).
    fn quad_buffer() -> Vec<u8> {
        let mut b = Vec::new();
        for p in [
            [0.0f32, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ] {
            b.extend(p.iter().flat_map(|x| x.to_le_bytes()));
        }
        for c in [
            [1.0f32, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [0.5, 0.5, 0.5],
        ] {
            b.extend(c.iter().flat_map(|x| x.to_le_bytes()));
        }
        for i in [0u16, 1, 2, 0, 2, 3] {
            b.extend(i.to_le_bytes());
        }
        b
    }

    /// The document: the quad instanced by two nodes; the second translated by (0, 0, 2)
    /// under a parent scaled by (-1, 1, 1) (a mirror).
    fn document(buffer_uri: Option<&str>, len: usize) -> String {
        let uri = buffer_uri
            .map(|u| format!(r#""uri": "{u}", "#))
            .unwrap_or_default();
        format!(
            r#"{{
  "asset": {{"version": "2.0"}},
  "scene": 0,
  "scenes": [{{"nodes": [0, 1]}}],
  "nodes": [
    {{"mesh": 0}},
    {{"scale": [-1, 1, 1], "children": [2]}},
    {{"mesh": 0, "translation": [0, 0, 2]}}
  ],
  "meshes": [{{"primitives": [{{
    "attributes": {{"POSITION": 0, "COLOR_0": 1}},
    "indices": 2,
    "mode": 4
  }}]}}],
  "buffers": [{{{uri}"byteLength": {len}}}],
  "bufferViews": [
    {{"buffer": 0, "byteOffset": 0, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 48, "byteLength": 48}},
    {{"buffer": 0, "byteOffset": 96, "byteLength": 12}}
  ],
  "accessors": [
    {{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
      "min": [0, 0, 0], "max": [1, 1, 0]}},
    {{"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"}},
    {{"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}}
  ]
}}"#
        )
    }

    fn check(m: &Mesh, r: &LoadReport) {
        assert_eq!(m.vertex_count(), 8);
        assert_eq!(
            m.faces,
            vec![[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]],
            "second instance is mirrored, so its winding is reversed"
        );
        assert_eq!(m.positions[2], Vec3::new(1.0, 1.0, 0.0));
        assert_eq!(m.positions[6], Vec3::new(-1.0, 1.0, 2.0));
        let c = m.vertex_colors.as_ref().expect("COLOR_0");
        assert_eq!(c[1], [0.0, 1.0, 0.0]);
        assert_eq!(c[7], [0.5, 0.5, 0.5]);
        assert!(m.uvs.is_none());
        assert_eq!(r.format, "gltf");
        assert_eq!(r.source_faces, 4);
        // Orientation check: both instances face +z after the winding fix.
        let n = m.face_normals();
        assert_eq!(n[0], Vec3::Z);
        assert_eq!(n[2], Vec3::Z);
    }

    #[test]
    fn gltf_with_external_buffer() {
        let dir = tempfile::tempdir().unwrap();
        let buf = quad_buffer();
        write(&dir, "quad.bin", &buf);
        let p = write(
            &dir,
            "quad.gltf",
            document(Some("quad.bin"), buf.len()).as_bytes(),
        );
        let (m, r) = load(&p, &LoadOptions::default()).unwrap();
        check(&m, &r);
    }

    #[test]
    fn glb_with_embedded_buffer() {
        let buf = quad_buffer();
        let mut json = document(None, buf.len()).into_bytes();
        json.resize(json.len().next_multiple_of(4), b' ');
        let mut bin = buf.clone();
        bin.resize(bin.len().next_multiple_of(4), 0);
        let total = 12 + 8 + json.len() + 8 + bin.len();
        let mut glb = Vec::new();
        glb.extend(b"glTF");
        glb.extend(2u32.to_le_bytes());
        glb.extend((total as u32).to_le_bytes());
        glb.extend((json.len() as u32).to_le_bytes());
        glb.extend(b"JSON");
        glb.extend(&json);
        glb.extend((bin.len() as u32).to_le_bytes());
        glb.extend(b"BIN\0");
        glb.extend(&bin);
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "quad.glb", &glb);
        let (m, r) = load(&p, &LoadOptions::default()).unwrap();
        check(&m, &r);
    }

    #[test]
    fn missing_buffer_and_bad_json_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            &dir,
            "nobuf.gltf",
            document(Some("gone.bin"), 108).as_bytes(),
        );
        match load(&p, &LoadOptions::default()) {
            Err(MeshError::Parse { location, .. }) => assert_eq!(location, "buffers"),
            other => panic!("expected Parse, got {other:?}"),
        }
        let p = write(&dir, "bad.gltf", b"{ not json");
        assert!(matches!(
            load(&p, &LoadOptions::default()),
            Err(MeshError::Parse { .. })
        ));
    }
}

//! The set-up of a recording as files one can look at (`meshgaze align`): the mesh in the
//! world, the eyes, a subsample of the gaze rays and where they land, as PLY and as a PNG, with
//! the alignment report of a full sampling run.

use std::path::Path;

use anyhow::Result;
use glam::{DVec3, Vec3};
use meshgaze_export::{write_json, write_mesh_ply, write_points_ply};
use meshgaze_gaze::{MeshPose, UpAxis};
use meshgaze_mesh::Mesh;
use meshgaze_render::{render_overlay, save_png, Overlay, RenderParams};
use meshgaze_sampling::{grazing::keep_hit, Caster, SampleRay, SamplingParams, SamplingSummary};

use crate::acquisition::Inputs;
use crate::records::{AlignRecord, MeshRecord, Provenance, SceneRecord};
use crate::run::SamplingSources;

/// What the pictures show: gaze rays drawn (evenly spread over the recording) and the side of
/// each view of `setup.png` in pixels.
pub struct SetupView {
    pub rays: usize,
    pub size: u32,
}

/// Colours of the marks: eyes, kept hits and rays, hits dropped by the grazing filter, misses.
const EYE: [u8; 3] = [30, 90, 220];
const KEPT: [u8; 3] = [20, 170, 60];
const DROPPED: [u8; 3] = [240, 150, 0];
const MISS: [u8; 3] = [220, 30, 30];

/// Where one drawn gaze ray goes, in the world frame.
struct Traced {
    eye: Vec3,
    end: Vec3,
    colour: [u8; 3],
    hit: bool,
}

/// Traces each sample's gaze ray in the mesh frame and brings it into the world with `pose`;
/// a miss is drawn as long as the eye's distance to the mesh centre plus half its diagonal.
fn trace(
    mesh: &Mesh,
    caster: &Caster,
    rays: &[SampleRay],
    params: &SamplingParams,
    pose: &MeshPose,
) -> Vec<Traced> {
    let normals = mesh.face_normals();
    let (lo, hi) = mesh.aabb();
    let centre = ((lo + hi) * 0.5).as_dvec3();
    let half = 0.5 * mesh.aabb_diagonal() as f64;
    let world = |p: DVec3| pose.mesh_to_world(p).as_vec3();
    rays.iter()
        .map(|r| {
            let (o, d) = (r.ray.origin, r.ray.direction);
            let (end, colour, hit) = match caster.closest_hit(o, d) {
                Some(h) => {
                    let n = normals[h.face as usize].as_dvec3();
                    let kept = keep_hit(n, d, params.grazing_threshold, params.two_sided);
                    (o + d * h.t as f64, if kept { KEPT } else { DROPPED }, true)
                }
                None => (o + d * ((centre - o).length() + half), MISS, false),
            };
            Traced {
                eye: world(o),
                end: world(end),
                colour,
                hit,
            }
        })
        .collect()
}

/// Every `len / n`-th of `len` items (all of them when `n >= len`).
fn spread(len: usize, n: usize) -> impl Iterator<Item = usize> {
    let n = n.min(len);
    (0..n).map(move |k| k * len / n)
}

/// Writes `mesh_world.ply`, `eyes.ply`, `hits.ply`, `rays.ply`, `setup.png` and
/// `alignment.json` of `inputs` cast with `params` (whose full run gave `summary`) into `dir`.
pub fn write_setup(
    dir: &Path,
    inputs: &Inputs,
    caster: &Caster,
    params: &SamplingParams,
    summary: &SamplingSummary,
    sources: &SamplingSources,
    view: &SetupView,
) -> Result<()> {
    let mesh = &inputs.prepared.mesh;
    let diagonal = mesh.aabb_diagonal() as f64;
    let frame_yaw_deg = 0.0;
    let pose = inputs.scene.pose(frame_yaw_deg, diagonal);
    let rays = inputs.recording.mesh_rays(&inputs.scene, diagonal);
    let traced = trace(mesh, caster, &rays, params, &pose);
    // === Write
    let comment = |what: &str| {
        vec![format!(
            "meshgaze align: {what}, world frame (right-handed, y up, metres), turntable at yaw {frame_yaw_deg}"
        )]
    };
    let mut world = mesh.clone();
    for p in &mut world.positions {
        *p = pose.mesh_to_world(p.as_dvec3()).as_vec3();
    }
    write_mesh_ply(
        &dir.join("mesh_world.ply"),
        &world,
        None,
        None,
        &comment("the mesh"),
    )?;
    let eyes: Vec<[f32; 3]> = traced.iter().map(|t| t.eye.to_array()).collect();
    write_points_ply(
        &dir.join("eyes.ply"),
        &eyes,
        &vec![EYE; eyes.len()],
        &[],
        &comment("eye positions"),
    )?;
    let hits: Vec<&Traced> = traced.iter().filter(|t| t.hit).collect();
    let hit_points: Vec<[f32; 3]> = hits.iter().map(|t| t.end.to_array()).collect();
    let hit_colours: Vec<[u8; 3]> = hits.iter().map(|t| t.colour).collect();
    write_points_ply(
        &dir.join("hits.ply"),
        &hit_points,
        &hit_colours,
        &[],
        &comment("gaze hits (green kept, orange dropped by the grazing filter)"),
    )?;
    let drawn: Vec<&Traced> = spread(traced.len(), view.rays)
        .map(|i| &traced[i])
        .collect();
    let ends: Vec<[f32; 3]> = drawn
        .iter()
        .flat_map(|t| [t.eye.to_array(), t.end.to_array()])
        .collect();
    let end_colours: Vec<[u8; 3]> = drawn.iter().flat_map(|t| [t.colour; 2]).collect();
    let edges: Vec<[u32; 2]> = (0..drawn.len() as u32)
        .map(|k| [2 * k, 2 * k + 1])
        .collect();
    write_points_ply(
        &dir.join("rays.ply"),
        &ends,
        &end_colours,
        &edges,
        &comment("gaze rays (green kept, orange dropped, red missed)"),
    )?;
    // The picture shows the drawn rays only, with their eyes and hits; the PLY files hold all.
    let points: Vec<(Vec3, [u8; 3])> = drawn
        .iter()
        .flat_map(|t| {
            [(t.eye, EYE)]
                .into_iter()
                .chain(t.hit.then_some((t.end, t.colour)))
        })
        .collect();
    let segments: Vec<(Vec3, Vec3, [u8; 3])> =
        drawn.iter().map(|t| (t.eye, t.end, t.colour)).collect();
    let render = RenderParams {
        views: 2,
        size: view.size,
        elevation_deg: 30.0,
        azimuth_deg: 30.0,
        up: UpAxis::Y,
        ..RenderParams::default()
    };
    let overlay = Overlay {
        points: &points,
        segments: &segments,
        point_px: 3,
    };
    save_png(
        &dir.join("setup.png"),
        &render_overlay(&world, &overlay, &render)?,
    )?;
    let record = AlignRecord {
        provenance: Provenance::now(),
        mesh: MeshRecord::new(sources.mesh, &inputs.prepared),
        gaze: sources.gaze,
        scene: SceneRecord {
            path: sources.scene,
            values: &inputs.scene,
        },
        strategy: params.strategy,
        rays_drawn: drawn.len(),
        metres_per_mesh_unit: pose.scale,
        frame_yaw_deg,
        alignment: &summary.alignment,
    };
    write_json(&dir.join("alignment.json"), &record)?;
    Ok(())
}

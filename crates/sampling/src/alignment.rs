//! Alignment sanity report: whether the gaze rays and the mesh were put in the same place at
//! the same scale. A misplaced mesh (wrong units, no scene, wrong up axis) still gives per-face
//! hits, just wrong ones; these figures make that visible and [`AlignmentReport::check`] names
//! the likely cause and the scene setting that fixes it.

use glam::DVec3;
use meshgaze_mesh::Mesh;
use serde::Serialize;

use crate::{RayCounts, SampleRay};

/// Below this share of cast rays that hit the mesh, the rays mostly miss it (correct simulated
/// recordings hit 77-93%).
pub const MIN_HIT_RATE: f64 = 0.2;
/// Below this share of cast rays kept by the grazing filter (Eq. 5), with enough of them
/// hitting, the observers look past the mesh or at it from below: it is turned the wrong way.
/// Correct simulated recordings of the demo and of the real test meshes keep 77-93%.
pub const MIN_KEPT_RATE: f64 = 0.5;
/// Above this share of samples whose eye lies inside the mesh's bounding box, the observers
/// stand inside the mesh.
pub const MAX_EYES_INSIDE: f64 = 0.5;
/// Above this median eye-to-mesh distance, in mesh diagonals, the mesh is a speck in view.
pub const MAX_EYE_DISTANCE_DIAGONALS: f64 = 100.0;
/// Above this world size (AABB diagonal, metres) the mesh is larger than any shown object.
pub const MAX_MESH_SIZE_M: f64 = 100.0;
/// Below this world size (metres) the mesh is smaller than anything one can look at in VR.
pub const MIN_MESH_SIZE_M: f64 = 0.005;
/// The most-hit faces whose share of the kept hits is reported.
pub const TOP_FACES: usize = 10;
/// Above this share of kept hits on the [`TOP_FACES`] most-hit faces, the hits pile up where
/// the eyes touch the surface...
pub const MAX_TOP_FACES_SHARE: f64 = 0.5;
/// ...on meshes with at least this many faces (on smaller ones a few faces are the mesh)...
pub const MIN_FACES_FOR_CONCENTRATION: usize = 1000;
/// ...and with at least this many kept hits (fewer say little).
pub const MIN_KEPT_FOR_CONCENTRATION: u64 = 1000;

/// Where the gaze rays start and land relative to the mesh, for one sampling run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlignmentReport {
    /// Rays that hit any face, over rays cast.
    pub hit_rate: f64,
    /// Hits kept by the grazing filter, over rays cast.
    pub kept_rate: f64,
    /// Samples (and so rays) whose eye lies inside the mesh's bounding box (in the mesh's own
    /// frame: the box turns with the mesh).
    pub eyes_inside_box: f64,
    /// Median distance from the eye to the centre of the mesh's bounding box, in metres and
    /// in mesh diagonals.
    pub eye_distance_median_m: f64,
    pub eye_distance_median_diagonals: f64,
    /// The mesh's AABB diagonal in the world, metres.
    pub mesh_size_m: f64,
    /// Share of kept hits on the [`TOP_FACES`] most-hit faces.
    pub top_faces_share: f64,
    /// The fewest faces that hold half of the kept hits.
    pub faces_for_half: usize,
    /// Faces with at least one kept hit.
    pub faces_hit: usize,
    /// What looks wrong, with the likely cause and the setting that fixes it.
    pub warnings: Vec<String>,
}

impl AlignmentReport {
    /// The report of one run: `rays` in the mesh file's frame, `metres_per_unit` the world
    /// length of one mesh unit (the scene's pose scale), `face_hits` the kept hits per face.
    /// `identity_scene` says that no scene moved the mesh (the hint in [`Self::check`]).
    pub fn new(
        mesh: &Mesh,
        rays: &[SampleRay],
        counts: &RayCounts,
        face_hits: &[impl Copy + Into<f64>],
        metres_per_unit: f64,
        identity_scene: bool,
    ) -> AlignmentReport {
        let (lo, hi) = mesh.aabb();
        let (lo, hi) = (lo.as_dvec3(), hi.as_dvec3());
        let centre = (lo + hi) * 0.5;
        let diagonal = (hi - lo).length();
        let inside = |p: DVec3| p.cmpge(lo).all() && p.cmple(hi).all();
        let eyes_inside = rays.iter().filter(|r| inside(r.ray.origin)).count();
        let mut distances: Vec<f64> = rays
            .iter()
            .map(|r| (r.ray.origin - centre).length())
            .collect();
        let median = median(&mut distances);
        let (top_faces_share, faces_for_half, faces_hit) = concentration(face_hits);
        let mut report = AlignmentReport {
            hit_rate: ratio(counts.rays_hit, counts.rays_cast),
            kept_rate: ratio(counts.rays_kept, counts.rays_cast),
            eyes_inside_box: ratio(eyes_inside as u64, rays.len() as u64),
            eye_distance_median_m: median * metres_per_unit,
            eye_distance_median_diagonals: if diagonal > 0.0 {
                median / diagonal
            } else {
                0.0
            },
            mesh_size_m: diagonal * metres_per_unit,
            top_faces_share,
            faces_for_half,
            faces_hit,
            warnings: Vec::new(),
        };
        report.warnings = report.check(identity_scene, counts, face_hits.len());
        report
    }

    /// What looks misaligned, one message each, naming the likely cause and the fix. Empty for
    /// a set-up where the observers look at the mesh from outside at a plausible scale.
    /// `identity_scene` adds, when anything else fires, that the mesh sits as stored.
    pub fn check(&self, identity_scene: bool, counts: &RayCounts, faces: usize) -> Vec<String> {
        let pct = |v: f64| format!("{:.0}%", 100.0 * v);
        let mut w = Vec::new();
        if counts.rays_cast > 0 && self.hit_rate < MIN_HIT_RATE {
            w.push(format!(
                "{} of rays miss the mesh: is the mesh in mm? try --scene with units/mesh_size (or check up_axis and mesh_position)",
                pct(1.0 - self.hit_rate)
            ));
        } else if counts.rays_cast > 0 && self.kept_rate < MIN_KEPT_RATE {
            w.push(format!(
                "only {} of rays kept ({} hit the mesh): wrong up_axis or handedness in the scene?",
                pct(self.kept_rate),
                pct(self.hit_rate)
            ));
        }
        if self.eyes_inside_box > MAX_EYES_INSIDE {
            w.push(format!(
                "{} of ray origins are inside the mesh's bounding box: the observers are inside the mesh ({:.3} m across); is it in mm or cm? set units or mesh_size in the scene",
                pct(self.eyes_inside_box),
                self.mesh_size_m
            ));
        }
        if self.eye_distance_median_diagonals > MAX_EYE_DISTANCE_DIAGONALS {
            w.push(format!(
                "the eyes are {:.0} mesh diagonals from the mesh ({:.3} m away from a {:.4} m mesh): is the log in mm (units = \"mm\"), or the mesh too small? set mesh_size in the scene",
                self.eye_distance_median_diagonals,
                self.eye_distance_median_m,
                self.mesh_size_m
            ));
        }
        if self.mesh_size_m > MAX_MESH_SIZE_M {
            w.push(format!(
                "the mesh is {:.1} m across in the world: is it in mm or cm? set mesh_size (or mesh_scale) in the scene",
                self.mesh_size_m
            ));
        } else if self.mesh_size_m > 0.0 && self.mesh_size_m < MIN_MESH_SIZE_M {
            w.push(format!(
                "the mesh is {:.4} m across in the world: is the log in mm (units = \"mm\"), or mesh_scale too small? set mesh_size in the scene",
                self.mesh_size_m
            ));
        }
        if faces >= MIN_FACES_FOR_CONCENTRATION
            && counts.rays_kept >= MIN_KEPT_FOR_CONCENTRATION
            && self.top_faces_share > MAX_TOP_FACES_SHARE
        {
            w.push(format!(
                "{} of kept hits fall on {} faces (of {faces}; half on {}): the eyes are inside or against the mesh; check units/mesh_size in the scene",
                pct(self.top_faces_share),
                self.faces_hit.min(TOP_FACES),
                self.faces_for_half
            ));
        }
        if identity_scene && !w.is_empty() {
            w.push(
                "no --scene: the mesh sits in world space as stored; a recording made for a scene needs its --scene"
                    .to_string(),
            );
        }
        w
    }

    /// The report in one line, for the terminal.
    pub fn describe(&self) -> String {
        format!(
            "alignment: {:.1}% of rays hit, {:.1}% kept; {:.1}% of eyes inside the mesh's box; eyes {:.2} m ({:.2} diagonals) from a {:.3} m mesh; top {TOP_FACES} faces hold {:.1}% of kept hits, half on {} faces",
            100.0 * self.hit_rate,
            100.0 * self.kept_rate,
            100.0 * self.eyes_inside_box,
            self.eye_distance_median_m,
            self.eye_distance_median_diagonals,
            self.mesh_size_m,
            100.0 * self.top_faces_share,
            self.faces_for_half
        )
    }
}

/// `a / b`, 0 when `b` is 0.
fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// The median (mean of the two middle values for an even count), 0 for none.
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Share of the hits on the [`TOP_FACES`] most-hit faces, the fewest faces that hold half of
/// them, and the faces hit at all.
fn concentration<T: Copy + Into<f64>>(face_hits: &[T]) -> (f64, usize, usize) {
    let mut hit: Vec<f64> = face_hits
        .iter()
        .map(|&h| h.into())
        .filter(|&h| h > 0.0)
        .collect();
    hit.sort_unstable_by(|a, b| b.total_cmp(a));
    let total: f64 = hit.iter().sum();
    if total <= 0.0 {
        return (0.0, 0, 0);
    }
    let top: f64 = hit.iter().take(TOP_FACES).sum();
    let mut acc = 0.0;
    let half = hit
        .iter()
        .position(|&h| {
            acc += h;
            2.0 * acc >= total
        })
        .map_or(hit.len(), |i| i + 1);
    (top / total, half, hit.len())
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_gaze::Ray;
    use meshgaze_mesh::procedural;

    fn ray_from(origin: DVec3) -> SampleRay {
        SampleRay {
            subject: 0,
            index: 0,
            ray: Ray {
                origin,
                direction: (-origin).normalize_or(DVec3::X),
            },
        }
    }

    fn counts(cast: u64, hit: u64, kept: u64) -> RayCounts {
        RayCounts {
            samples_cast: cast,
            rays_cast: cast,
            rays_hit: hit,
            rays_kept: kept,
        }
    }

    /// Hits spread evenly over every face of a 1280-face sphere.
    fn spread(mesh: &Mesh) -> Vec<u32> {
        vec![10; mesh.faces.len()]
    }

    #[test]
    fn concentration_by_hand() {
        // 20 hits over 9 faces, sorted 6, 4, 2, 2, 2, 1, 1, 1, 1: all on the top 10.
        let (top, half, hit) = concentration(&[0, 1, 6, 2, 0, 4, 2, 1, 2, 1, 1]);
        assert_eq!(hit, 9);
        assert!((top - 1.0).abs() < 1e-12);
        // 6 + 4 = 10 of 20: two faces hold half.
        assert_eq!(half, 2);
        let many: Vec<u32> = (0..20).map(|i| if i == 0 { 11 } else { 1 }).collect();
        let (top, half, _) = concentration(&many);
        assert!((top - 20.0 / 30.0).abs() < 1e-12);
        // 11 + 4 * 1 = 15 of 30.
        assert_eq!(half, 5);
        assert_eq!(concentration(&[0u32, 0]), (0.0, 0, 0));
        // Duration-weighted hits: 0.5 s on one face, 0.1 s on four others.
        let (top, half, hit) = concentration(&[0.5f64, 0.1, 0.1, 0.0, 0.1, 0.1]);
        assert_eq!((half, hit), (1, 5));
        assert!((top - 1.0).abs() < 1e-12);
    }

    #[test]
    fn median_by_hand() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 2.0, 3.0]), 2.5);
        assert_eq!(median(&mut []), 0.0);
    }

    #[test]
    fn observers_outside_a_metre_sphere_raise_nothing() {
        // A unit-radius sphere (diagonal 2 sqrt 3), eyes 3 m from its centre, in metres.
        let mesh = procedural::icosphere(1.0, 3);
        let rays: Vec<SampleRay> = (0..100)
            .map(|k| {
                let a = k as f64 * 0.1;
                ray_from(DVec3::new(3.0 * a.cos(), 0.2, 3.0 * a.sin()))
            })
            .collect();
        let r = AlignmentReport::new(
            &mesh,
            &rays,
            &counts(100, 95, 90),
            &spread(&mesh),
            1.0,
            true,
        );
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        assert_eq!(r.eyes_inside_box, 0.0);
        let d = (9.0f64 + 0.04).sqrt();
        assert!((r.eye_distance_median_m - d).abs() < 1e-6);
        assert!((r.eye_distance_median_diagonals - d / r.mesh_size_m).abs() < 1e-9);
        assert!((r.hit_rate - 0.95).abs() < 1e-12 && (r.kept_rate - 0.9).abs() < 1e-12);
        assert!((r.top_faces_share - 10.0 / mesh.faces.len() as f64).abs() < 1e-12);
        assert_eq!(r.faces_for_half, mesh.faces.len() / 2);
    }

    #[test]
    fn each_misalignment_names_its_cause() {
        let mesh = procedural::icosphere(1.0, 3);
        let outside: Vec<SampleRay> = (0..10)
            .map(|_| ray_from(DVec3::new(0.0, 0.0, 3.0)))
            .collect();
        let at = |c: RayCounts, rays: &[SampleRay], hits: &[u32], scale: f64, identity: bool| {
            AlignmentReport::new(&mesh, rays, &c, hits, scale, identity).warnings
        };
        let even = spread(&mesh);
        // Rays that miss, with no scene: the miss and the hint.
        let w = at(counts(1000, 80, 70), &outside, &even, 1.0, true);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(
            w[0].starts_with("92% of rays miss the mesh: is the mesh in mm?"),
            "{w:?}"
        );
        assert!(w[1].starts_with("no --scene"), "{w:?}");
        // The same with a scene: no hint.
        assert_eq!(
            at(counts(1000, 80, 70), &outside, &even, 1.0, false).len(),
            1
        );
        // Hits that fail the grazing filter.
        let w = at(counts(1000, 900, 50), &outside, &even, 1.0, false);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(w[0].starts_with("only 5% of rays kept"), "{w:?}");
        assert!(w[0].contains("up_axis"));
        // Eyes inside the box, all hits on 7 faces.
        let inside: Vec<SampleRay> = (0..10)
            .map(|_| ray_from(DVec3::new(0.1, 0.0, 0.0)))
            .collect();
        let mut seven = vec![0u32; mesh.faces.len()];
        seven[..7].fill(1000);
        let w = at(counts(10_000, 9000, 7000), &inside, &seven, 1.0, false);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!(w[0].starts_with("100% of ray origins are inside"), "{w:?}");
        assert!(
            w[1].starts_with("100% of kept hits fall on 7 faces"),
            "{w:?}"
        );
        // A mesh of about 3.5 km (units of 1000 m): too large, observers inside.
        let diagonal = mesh.aabb_diagonal() as f64;
        let w = at(counts(1000, 900, 800), &inside, &even, 1000.0, false);
        let size = format!("the mesh is {:.1} m across", 1000.0 * diagonal);
        assert!(w.iter().any(|m| m.starts_with(&size)), "{w:?}");
        // Eyes 3000 mesh units (3 m) from a 3.5 mm mesh: a speck, too small.
        let far: Vec<SampleRay> = (0..10)
            .map(|_| ray_from(DVec3::new(0.0, 0.0, 3000.0)))
            .collect();
        let w = at(counts(1000, 900, 800), &far, &even, 1e-3, false);
        assert!(w.iter().any(|m| m.starts_with("the eyes are")), "{w:?}");
        assert!(
            w.iter()
                .any(|m| m.starts_with(&format!("the mesh is {:.4} m", 1e-3 * diagonal))),
            "{w:?}"
        );
    }

    #[test]
    fn few_faces_or_few_hits_never_count_as_concentrated() {
        let small = procedural::icosphere(1.0, 1);
        let rays = [ray_from(DVec3::new(0.0, 0.0, 3.0))];
        let mut hits = vec![0u32; small.faces.len()];
        hits[0] = 5000;
        let r = AlignmentReport::new(&small, &rays, &counts(5000, 5000, 5000), &hits, 1.0, false);
        assert_eq!(r.top_faces_share, 1.0);
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
        let big = procedural::icosphere(1.0, 3);
        let mut hits = vec![0u32; big.faces.len()];
        hits[0] = 999;
        let r = AlignmentReport::new(&big, &rays, &counts(999, 999, 999), &hits, 1.0, false);
        assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    }
}

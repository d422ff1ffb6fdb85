//! How the mesh was shown: its world pose, size, up axis and turntable, and the log's units and
//! handedness. Read from a TOML scene file (see docs/formats.md).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::{Frame, GazeError, Ray, Units};

/// Which axis of the mesh file points up in the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    #[default]
    Y,
    Z,
}

/// The turntable: the mesh turns about the world up axis (+y) through its position.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TurntableParams {
    /// Speed in degrees per second, positive counter-clockwise seen from above in the log's
    /// handedness. The paper's protocol uses 15.
    pub speed_deg_s: f64,
    /// Yaw at t = 0 for subjects not listed in `start_yaw_deg_by_subject`.
    pub start_yaw_deg: f64,
    pub start_yaw_deg_by_subject: BTreeMap<String, f64>,
}

impl Default for TurntableParams {
    fn default() -> Self {
        TurntableParams {
            speed_deg_s: 0.0,
            start_yaw_deg: 0.0,
            start_yaw_deg_by_subject: BTreeMap::new(),
        }
    }
}

/// A scene file. Without one, the mesh sits in world space as stored, unrotated
/// ([`Scene::default`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scene {
    /// Units of the log's positions (and of `mesh_position` and `mesh_size`).
    pub units: Units,
    /// Frame of the log's positions, rotations and yaws (and of `mesh_position` and
    /// `mesh_rotation`).
    pub handedness: Frame,
    /// Mesh origin in the world, in log units and handedness.
    pub mesh_position: [f64; 3],
    /// Extra mesh orientation as a quaternion `[x, y, z, w]` in log handedness, applied after
    /// the up-axis change and before the turntable yaw.
    pub mesh_rotation: [f64; 4],
    /// World units (log units) per mesh-file unit. Ignored when `mesh_size` is set.
    pub mesh_scale: f64,
    /// If set, the mesh is scaled so its AABB diagonal is this long in the world (log units).
    pub mesh_size: Option<f64>,
    /// The mesh file's up axis (`y` or `z`); `z` is rotated to the world's y.
    pub up_axis: UpAxis,
    pub turntable: TurntableParams,
    /// One section per stimulus of a multi-stimulus session (`[stimuli.NAME]`): its mesh and
    /// what differs from the defaults above. Empty in a one-stimulus scene.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub stimuli: BTreeMap<String, StimulusScene>,
}

/// A `[stimuli.NAME]` section: the stimulus's mesh file (relative to the scene file) and the
/// scene keys it overrides; keys left out keep the top-level values.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StimulusScene {
    pub mesh: Option<PathBuf>,
    pub mesh_position: Option<[f64; 3]>,
    pub mesh_rotation: Option<[f64; 4]>,
    pub mesh_scale: Option<f64>,
    pub mesh_size: Option<f64>,
    pub up_axis: Option<UpAxis>,
    pub turntable: Option<TurntableOverride>,
}

/// A stimulus's `[stimuli.NAME.turntable]`: the turntable keys it overrides.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TurntableOverride {
    pub speed_deg_s: Option<f64>,
    pub start_yaw_deg: Option<f64>,
    pub start_yaw_deg_by_subject: Option<BTreeMap<String, f64>>,
}

impl Default for Scene {
    fn default() -> Self {
        Scene {
            units: Units::M,
            handedness: Frame::RIGHT,
            mesh_position: [0.0; 3],
            mesh_rotation: [0.0, 0.0, 0.0, 1.0],
            mesh_scale: 1.0,
            mesh_size: None,
            up_axis: UpAxis::Y,
            turntable: TurntableParams::default(),
            stimuli: BTreeMap::new(),
        }
    }
}

/// The mesh's pose at one instant: `world = translation + rotation * (scale * mesh)`, in the
/// right-handed world frame in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MeshPose {
    pub translation: DVec3,
    pub rotation: DQuat,
    pub scale: f64,
}

impl MeshPose {
    pub fn mesh_to_world(&self, p: DVec3) -> DVec3 {
        self.translation + self.rotation * (p * self.scale)
    }

    /// A world ray in the mesh's frame (direction renormalized).
    pub fn ray_to_mesh(&self, ray: Ray) -> Ray {
        let inv = self.rotation.inverse();
        Ray {
            origin: inv * (ray.origin - self.translation) / self.scale,
            direction: (inv * ray.direction).normalize(),
        }
    }
}

impl Scene {
    /// Reads and checks a scene file.
    pub fn load(path: &Path) -> Result<Scene, GazeError> {
        let text = std::fs::read_to_string(path).map_err(|source| GazeError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let scene: Scene = toml::from_str(&text).map_err(|e| GazeError::Scene {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let mut scene = scene;
        let error = |message| GazeError::Scene {
            path: path.to_path_buf(),
            message,
        };
        scene.check().map_err(error)?;
        let dir = path.parent().unwrap_or(Path::new(""));
        for (name, section) in &mut scene.stimuli {
            crate::recording::check_stimulus_name(name)
                .map_err(|m| error(format!("[stimuli.{name}]: {m}")))?;
            if let Some(mesh) = &mut section.mesh {
                if mesh.is_relative() {
                    *mesh = dir.join(&*mesh);
                }
            }
        }
        for name in scene.stimuli.keys() {
            scene
                .for_stimulus(name)
                .and_then(|(s, _)| s.check())
                .map_err(|m| error(format!("[stimuli.{name}]: {m}")))?;
        }
        Ok(scene)
    }

    /// The scene of stimulus `name`: the top-level keys with its `[stimuli.NAME]` section laid
    /// over them, and the section's mesh path (resolved against the scene file's folder by
    /// [`Scene::load`]). An error names the stimulus when the scene has no section for it.
    pub fn for_stimulus(&self, name: &str) -> Result<(Scene, Option<PathBuf>), String> {
        let section = self.stimuli.get(name).ok_or_else(|| {
            let known: Vec<&str> = self.stimuli.keys().map(String::as_str).collect();
            format!(
                "no [stimuli.{name}] section for stimulus {name:?} (the scene has: {})",
                if known.is_empty() {
                    "none".to_string()
                } else {
                    known.join(", ")
                }
            )
        })?;
        let mut scene = Scene {
            stimuli: BTreeMap::new(),
            ..self.clone()
        };
        let s = section.clone();
        scene.mesh_position = s.mesh_position.unwrap_or(scene.mesh_position);
        scene.mesh_rotation = s.mesh_rotation.unwrap_or(scene.mesh_rotation);
        scene.mesh_scale = s.mesh_scale.unwrap_or(scene.mesh_scale);
        scene.mesh_size = s.mesh_size.or(scene.mesh_size);
        scene.up_axis = s.up_axis.unwrap_or(scene.up_axis);
        if let Some(t) = s.turntable {
            let d = &mut scene.turntable;
            d.speed_deg_s = t.speed_deg_s.unwrap_or(d.speed_deg_s);
            d.start_yaw_deg = t.start_yaw_deg.unwrap_or(d.start_yaw_deg);
            if let Some(by) = t.start_yaw_deg_by_subject {
                d.start_yaw_deg_by_subject = by;
            }
        }
        Ok((scene, s.mesh))
    }

    /// Writes the scene as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_default()
    }

    fn check(&self) -> Result<(), String> {
        let finite = self
            .mesh_position
            .iter()
            .chain(&self.mesh_rotation)
            .all(|v| v.is_finite());
        if !finite {
            return Err("mesh_position and mesh_rotation must be finite".into());
        }
        let q = self.mesh_rotation;
        if (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt() < 1e-9 {
            return Err("mesh_rotation is a zero quaternion".into());
        }
        if !(self.mesh_scale.is_finite() && self.mesh_scale > 0.0) {
            return Err(format!("mesh_scale must be > 0, got {}", self.mesh_scale));
        }
        if let Some(s) = self.mesh_size {
            if !(s.is_finite() && s > 0.0) {
                return Err(format!("mesh_size must be > 0, got {s}"));
            }
        }
        if !self.turntable.speed_deg_s.is_finite() {
            return Err("turntable.speed_deg_s must be finite".into());
        }
        Ok(())
    }

    /// The start yaw of `subject` in degrees (log handedness).
    pub fn start_yaw_deg(&self, subject: &str) -> f64 {
        self.turntable
            .start_yaw_deg_by_subject
            .get(subject)
            .copied()
            .unwrap_or(self.turntable.start_yaw_deg)
    }

    /// The turntable yaw (log handedness, degrees) of `subject` at time `t`, unless the sample
    /// recorded the model's yaw itself.
    pub fn yaw_deg(&self, subject: &str, t: f64, recorded_yaw_deg: Option<f64>) -> f64 {
        recorded_yaw_deg
            .unwrap_or_else(|| self.start_yaw_deg(subject) + self.turntable.speed_deg_s * t)
    }

    /// The mesh pose for a given yaw; `mesh_diagonal` is the mesh file's AABB diagonal, used by
    /// `mesh_size`.
    pub fn pose(&self, yaw_deg: f64, mesh_diagonal: f64) -> MeshPose {
        let h = self.handedness;
        let m = self.units.to_metres();
        let up = match self.up_axis {
            UpAxis::Y => DQuat::IDENTITY,
            // z up -> y up: rotate -90 deg about x (z -> y, y -> -z).
            UpAxis::Z => DQuat::from_rotation_x(-std::f64::consts::FRAC_PI_2),
        };
        let [x, y, z, w] = self.mesh_rotation;
        let extra = h.rotation(DQuat::from_xyzw(x, y, z, w).normalize());
        let yaw = DQuat::from_rotation_y(h.yaw_deg(yaw_deg).to_radians());
        let scale = match self.mesh_size {
            Some(size) if mesh_diagonal > 0.0 => size / mesh_diagonal,
            _ => self.mesh_scale,
        } * m;
        MeshPose {
            translation: h.vector(DVec3::from(self.mesh_position)) * m,
            rotation: yaw * extra * up,
            scale,
        }
    }

    /// A world ray given in the log's units and handedness, in the frame of the mesh file.
    pub fn ray_in_mesh_frame(&self, log_ray: Ray, pose: &MeshPose) -> Ray {
        let h = self.handedness;
        let world = Ray {
            origin: h.vector(log_ray.origin) * self.units.to_metres(),
            direction: h.vector(log_ray.direction),
        };
        pose.ray_to_mesh(world)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_scene_is_identity() {
        let s = Scene::default();
        let pose = s.pose(0.0, 2.0);
        let r = Ray {
            origin: DVec3::new(1.0, 2.0, 3.0),
            direction: DVec3::new(0.0, 0.0, -1.0),
        };
        let m = s.ray_in_mesh_frame(r, &pose);
        assert!((m.origin - r.origin).length() < 1e-12);
        assert!((m.direction - r.direction).length() < 1e-12);
    }

    #[test]
    fn toml_round_trip_and_errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("scene.toml");
        std::fs::write(
            &p,
            "units = \"mm\"\nhandedness = \"unity\"\nmesh_position = [0, 1200, 1500]\nmesh_size = 500\nup_axis = \"z\"\n[turntable]\nspeed_deg_s = 15\n[turntable.start_yaw_deg_by_subject]\nP02 = 90\n",
        )
        .unwrap();
        let s = Scene::load(&p).unwrap();
        assert_eq!(s.units, Units::Mm);
        assert_eq!(s.start_yaw_deg("P02"), 90.0);
        assert_eq!(s.start_yaw_deg("P01"), 0.0);
        assert_eq!(
            Scene::load(&p).unwrap(),
            toml::from_str(&s.to_toml()).unwrap()
        );
        std::fs::write(&p, "mesh_scale = -1\n").unwrap();
        let e = Scene::load(&p).unwrap_err().to_string();
        assert!(e.contains("mesh_scale"), "{e}");
        std::fs::write(&p, "mesh_scael = 1\n").unwrap();
        let e = Scene::load(&p).unwrap_err().to_string();
        assert!(e.contains("mesh_scael"), "{e}");
    }

    #[test]
    fn z_up_mesh_and_size() {
        let s = Scene {
            up_axis: UpAxis::Z,
            mesh_size: Some(0.5),
            mesh_position: [0.0, 1.0, 0.0],
            ..Default::default()
        };
        let pose = s.pose(0.0, 2.0);
        // Mesh +z (up in the file) goes to world +y, scaled by 0.25.
        let p = pose.mesh_to_world(DVec3::new(0.0, 0.0, 2.0));
        assert!((p - DVec3::new(0.0, 1.5, 0.0)).length() < 1e-12);
    }

    #[test]
    fn stimulus_sections_override_the_defaults() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("session.toml");
        std::fs::write(
            &p,
            "mesh_size = 0.5\nmesh_position = [0, 1, 2]\n[turntable]\nspeed_deg_s = 10\nstart_yaw_deg = 5\n\
             [stimuli.bunny]\nmesh = \"bunny.ply\"\nmesh_position = [0, 1.2, 1.5]\n[stimuli.bunny.turntable]\nspeed_deg_s = 15\n\
             [stimuli.cube]\nmesh = \"/abs/cube.obj\"\n",
        )
        .unwrap();
        let s = Scene::load(&p).unwrap();
        let (bunny, mesh) = s.for_stimulus("bunny").unwrap();
        assert_eq!(mesh, Some(dir.path().join("bunny.ply")));
        assert_eq!(bunny.mesh_position, [0.0, 1.2, 1.5]);
        assert_eq!(bunny.mesh_size, Some(0.5));
        assert_eq!(bunny.turntable.speed_deg_s, 15.0);
        assert_eq!(bunny.turntable.start_yaw_deg, 5.0);
        assert!(bunny.stimuli.is_empty());
        let (cube, mesh) = s.for_stimulus("cube").unwrap();
        assert_eq!(mesh, Some(PathBuf::from("/abs/cube.obj")));
        assert_eq!(cube.turntable.speed_deg_s, 10.0);
        let e = s.for_stimulus("dragon").unwrap_err();
        assert!(e.contains("dragon") && e.contains("bunny, cube"), "{e}");
        // A one-stimulus scene writes no `stimuli` key.
        assert!(!Scene::default().to_toml().contains("stimuli"));
        for (text, needle) in [
            ("[stimuli.a]\nmesh_scale = -1\n", "[stimuli.a]: mesh_scale"),
            ("[stimuli.a]\nmesh_sise = 1\n", "mesh_sise"),
            ("[stimuli.\"a/b\"]\n", "plain folder name"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = Scene::load(&p).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        }
    }
}

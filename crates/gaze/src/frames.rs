//! Coordinate conventions of eye-tracking logs and their conversion to meshgaze's world frame:
//! right-handed, y up, metres.

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// Handedness of the log's coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Handedness {
    /// Right-handed, y up (OpenXR, OpenGL, glTF): used as is.
    #[default]
    Right,
    /// Unity's left-handed frame (x right, y up, z forward): z is mirrored on the way in.
    Unity,
}

/// Length unit of the log's positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    #[default]
    M,
    Mm,
}

impl Units {
    /// Metres per log unit.
    pub fn to_metres(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Mm => 1e-3,
        }
    }
}

impl Handedness {
    /// A log point or direction in the right-handed world frame (positions still in log units).
    pub fn vector(self, v: DVec3) -> DVec3 {
        match self {
            Handedness::Right => v,
            Handedness::Unity => DVec3::new(v.x, v.y, -v.z),
        }
    }

    /// A log rotation in the right-handed frame: mirroring z maps the rotation axis `a` to
    /// `(-a.x, -a.y, a.z)` with the same angle, i.e. `(x, y, z, w) -> (-x, -y, z, w)`.
    pub fn rotation(self, q: DQuat) -> DQuat {
        match self {
            Handedness::Right => q,
            Handedness::Unity => DQuat::from_xyzw(-q.x, -q.y, q.z, q.w),
        }
    }

    /// A yaw angle about +y in the right-handed frame (Unity's positive yaw turns the other way).
    pub fn yaw_deg(self, yaw: f64) -> f64 {
        match self {
            Handedness::Right => yaw,
            Handedness::Unity => -yaw,
        }
    }

    /// Inverse of [`Handedness::vector`] (the mirror is its own inverse).
    pub fn vector_back(self, v: DVec3) -> DVec3 {
        self.vector(v)
    }

    /// Inverse of [`Handedness::rotation`].
    pub fn rotation_back(self, q: DQuat) -> DQuat {
        self.rotation(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Rotating in Unity's frame then converting equals converting then rotating.
        #[test]
        fn unity_rotation_commutes_with_the_mirror(
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0, angle in -3.0f64..3.0,
            vx in -5.0f64..5.0, vy in -5.0f64..5.0, vz in -5.0f64..5.0,
        ) {
            let axis = DVec3::new(ax, ay, az);
            prop_assume!(axis.length() > 1e-3);
            let q = DQuat::from_axis_angle(axis.normalize(), angle);
            let v = DVec3::new(vx, vy, vz);
            let h = Handedness::Unity;
            let a = h.vector(q * v);
            let b = h.rotation(q) * h.vector(v);
            prop_assert!((a - b).length() < 1e-9);
        }
    }

    #[test]
    fn unity_yaw_turns_the_other_way() {
        let h = Handedness::Unity;
        let v = DVec3::new(0.0, 0.0, 1.0);
        let yaw = 30f64;
        let in_unity = DQuat::from_rotation_y(yaw.to_radians()) * v;
        let converted = DQuat::from_rotation_y(h.yaw_deg(yaw).to_radians()) * h.vector(v);
        assert!((h.vector(in_unity) - converted).length() < 1e-12);
    }
}

//! Rotations as loggers write them: unit quaternions, quaternions with `w` dropped, and Euler
//! angles applied about fixed axes in a stated order.

use glam::{DQuat, DVec3};

/// How far from unit length a logged quaternion may be (7 printed digits are ~1e-7).
pub const UNIT_TOLERANCE: f64 = 1e-3;

/// A rotation order: the axes (0 = x, 1 = y, 2 = z) in the order the rotations are applied
/// about fixed axes, e.g. `"ZXY"` = z first, then x, then y (Unity's `eulerAngles`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EulerOrder(pub [usize; 3]);

impl EulerOrder {
    /// Unity's `Quaternion.Euler`: z, then x, then y.
    pub const UNITY: EulerOrder = EulerOrder([2, 0, 1]);
    /// Every order of three distinct axes.
    pub const ALL: [&'static str; 6] = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"];

    pub fn parse(s: &str) -> Option<EulerOrder> {
        let mut axes = [0usize; 3];
        let bytes = s.as_bytes();
        if bytes.len() != 3 {
            return None;
        }
        for (a, b) in axes.iter_mut().zip(bytes) {
            *a = match b.to_ascii_uppercase() {
                b'X' => 0,
                b'Y' => 1,
                b'Z' => 2,
                _ => return None,
            };
        }
        let distinct = axes[0] != axes[1] && axes[1] != axes[2] && axes[0] != axes[2];
        distinct.then_some(EulerOrder(axes))
    }

    /// The rotation of angles (radians) about x, y and z applied in this order about fixed
    /// axes: `q = q_third * q_second * q_first`.
    pub fn quat(self, angles: DVec3) -> DQuat {
        if self == EulerOrder::UNITY {
            return crate::formats::unity_euler_rad(angles);
        }
        let about = |axis: usize| match axis {
            0 => DQuat::from_rotation_x(angles.x),
            1 => DQuat::from_rotation_y(angles.y),
            _ => DQuat::from_rotation_z(angles.z),
        };
        about(self.0[2]) * about(self.0[1]) * about(self.0[0])
    }
}

/// `w = sqrt(1 - x^2 - y^2 - z^2)` for a logger that dropped it; `Err(norm)` when the triplet
/// is longer than 1 beyond [`UNIT_TOLERANCE`] (it cannot be the vector part of a unit
/// quaternion). NaN stays NaN.
pub fn derive_w(v: DVec3) -> Result<DQuat, f64> {
    let s = v.length_squared();
    if s.is_nan() {
        return Ok(DQuat::from_xyzw(v.x, v.y, v.z, f64::NAN));
    }
    if s.sqrt() > 1.0 + UNIT_TOLERANCE {
        return Err(s.sqrt());
    }
    Ok(DQuat::from_xyzw(v.x, v.y, v.z, (1.0 - s).max(0.0).sqrt()))
}

/// What a logged quaternion is: usable, all zero (the logger's "no pose"), non-finite, or not
/// unit length (an error: the columns or their order are wrong).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum QuatCheck {
    Unit,
    Zero,
    NonFinite,
    NotUnit(f64),
}

pub fn check_unit(q: DQuat) -> QuatCheck {
    let n = q.length();
    if !n.is_finite() {
        QuatCheck::NonFinite
    } else if n == 0.0 {
        QuatCheck::Zero
    } else if (n - 1.0).abs() > UNIT_TOLERANCE {
        QuatCheck::NotUnit(n)
    } else {
        QuatCheck::Unit
    }
}

/// A signed axis `"+x"`, `"-z"`, ... as a unit vector.
pub fn signed_axis(s: &str) -> Option<DVec3> {
    let (sign, axis) = match s.as_bytes() {
        [b'+', a] => (1.0, *a),
        [b'-', a] => (-1.0, *a),
        [a] => (1.0, *a),
        _ => return None,
    };
    let v = match axis.to_ascii_lowercase() {
        b'x' => DVec3::X,
        b'y' => DVec3::Y,
        b'z' => DVec3::Z,
        _ => return None,
    };
    Some(v * sign)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_compose_about_fixed_axes() {
        let a = DVec3::new(0.3, -0.7, 1.1);
        let zxy = EulerOrder::parse("ZXY").unwrap();
        assert_eq!(zxy, EulerOrder::UNITY);
        // Unity's fast path equals the generic product y * x * z.
        let generic =
            DQuat::from_rotation_y(a.y) * DQuat::from_rotation_x(a.x) * DQuat::from_rotation_z(a.z);
        assert!(zxy.quat(a).dot(generic).abs() > 1.0 - 1e-12);
        // XYZ: x first, so a vector on x is untouched by it and then turned by y and z.
        let xyz = EulerOrder::parse("xyz").unwrap();
        let v = xyz.quat(a) * DVec3::X;
        let w = DQuat::from_rotation_z(a.z) * (DQuat::from_rotation_y(a.y) * DVec3::X);
        assert!((v - w).length() < 1e-12);
        assert!(EulerOrder::parse("XXY").is_none() && EulerOrder::parse("XY").is_none());
        for o in EulerOrder::ALL {
            assert!(EulerOrder::parse(o).is_some());
        }
    }

    #[test]
    fn w_is_derived_inside_the_unit_ball_only() {
        let q = DQuat::from_rotation_y(0.8);
        let d = derive_w(DVec3::new(q.x, q.y, q.z)).unwrap();
        assert!((d.w - q.w).abs() < 1e-12);
        assert!(derive_w(DVec3::new(0.9, 0.9, 0.0)).is_err());
        assert!(derive_w(DVec3::NAN).unwrap().w.is_nan());
        assert_eq!(
            check_unit(DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0)),
            QuatCheck::Zero
        );
        assert!(
            matches!(check_unit(DQuat::from_xyzw(0.0, 0.0, 0.0, 2.0)), QuatCheck::NotUnit(n) if n == 2.0)
        );
        assert_eq!(signed_axis("-z"), Some(DVec3::NEG_Z));
        assert_eq!(signed_axis("+q"), None);
    }
}

//! Coordinate frames of eye-tracking logs and scenes, and their conversion to meshgaze's world
//! frame: right-handed, y up, -z forward (OpenXR's), metres.
//!
//! A [`Frame`] is a signed permutation of the axes: `world = M * v`. Engines differ by which axis
//! is up, which is forward and the handedness; every preset and every `{ handedness, up,
//! forward }` table is such a matrix, so conversions are exact (sign flips and swaps only).

use std::fmt;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// A log's or scene's coordinate frame (docs/formats.md, "Frames").
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Frame {
    /// Rows of `M`: world axis `i` = `sum_j m[i][j] * v[j]`.
    m: [[i8; 3]; 3],
}

/// One signed axis, `"+x"` ... `"-z"`.
#[derive(Clone, Copy, PartialEq, Eq, Debug)]
struct Axis {
    index: usize,
    sign: i8,
}

impl Axis {
    fn parse(s: &str) -> Option<Axis> {
        let s = s.trim();
        let (sign, rest) = match s.as_bytes().first()? {
            b'+' => (1, &s[1..]),
            b'-' => (-1, &s[1..]),
            _ => (1, s),
        };
        let index = match rest.to_ascii_lowercase().as_str() {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            _ => return None,
        };
        Some(Axis { index, sign })
    }

    fn vector(self) -> [i8; 3] {
        let mut v = [0; 3];
        v[self.index] = self.sign;
        v
    }

    fn name(self) -> String {
        format!(
            "{}{}",
            if self.sign > 0 { '+' } else { '-' },
            ["x", "y", "z"][self.index]
        )
    }
}

/// A signed unit axis vector's name, `+x` ... `-z`.
fn axis_name(v: DVec3) -> String {
    let a = v.to_array();
    let i = (0..3).find(|&i| a[i] != 0.0).unwrap_or(0);
    Axis {
        index: i,
        sign: if a[i] < 0.0 { -1 } else { 1 },
    }
    .name()
}

fn cross(a: [i8; 3], b: [i8; 3]) -> [i8; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Named frames, in the order they are listed in messages.
const PRESETS: [(&str, &str, &str, &str); 5] = [
    // (name, handedness, up, forward)
    ("right", "right", "+y", "-z"),
    ("unity", "left", "+y", "+z"),
    ("openxr", "right", "+y", "-z"),
    ("unreal", "left", "+z", "+x"),
    ("sranipal", "right", "+y", "+z"),
];

impl Frame {
    /// meshgaze's own frame (OpenXR, OpenGL, glTF): right-handed, y up, -z forward. Used as is.
    pub const RIGHT: Frame = Frame {
        m: [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
    };
    /// Unity: left-handed, y up, z forward, x right; z is mirrored on the way in.
    pub const UNITY: Frame = Frame {
        m: [[1, 0, 0], [0, 1, 0], [0, 0, -1]],
    };

    /// The preset names accepted wherever a frame is (`"right"` and `"openxr"` are one frame).
    pub fn preset_names() -> impl Iterator<Item = &'static str> {
        PRESETS.iter().map(|p| p.0)
    }

    /// A preset by name: `right`, `unity`, `openxr`, `unreal`, `sranipal`.
    pub fn preset(name: &str) -> Option<Frame> {
        let (_, h, up, fwd) = PRESETS.iter().find(|p| p.0 == name)?;
        Frame::from_axes(h, up, fwd).ok()
    }

    /// The frame with the given handedness (`left` | `right`), up and forward axes (`+y`, `-z`,
    /// ...). Right is `forward x up` in a right-handed frame and `up x forward` in a left-handed
    /// one; the three map to world +x, +y and -z.
    pub fn from_axes(handedness: &str, up: &str, forward: &str) -> Result<Frame, String> {
        let left = match handedness.trim() {
            "left" => true,
            "right" => false,
            other => return Err(format!("handedness {other:?} is not \"left\" or \"right\"")),
        };
        let up = Axis::parse(up).ok_or_else(|| format!("up {up:?} is not an axis like \"+y\""))?;
        let fwd = Axis::parse(forward)
            .ok_or_else(|| format!("forward {forward:?} is not an axis like \"-z\""))?;
        if up.index == fwd.index {
            return Err(format!(
                "up {} and forward {} are the same axis",
                up.name(),
                fwd.name()
            ));
        }
        let (u, f) = (up.vector(), fwd.vector());
        let r = if left { cross(u, f) } else { cross(f, u) };
        // M maps r -> +x, u -> +y, f -> -z: M = [x y -z] [r u f]^T (columns r, u, f orthonormal).
        let mut m = [[0i8; 3]; 3];
        for j in 0..3 {
            m[0][j] = r[j];
            m[1][j] = u[j];
            m[2][j] = -f[j];
        }
        Ok(Frame { m })
    }

    fn apply(m: &[[i8; 3]; 3], v: DVec3) -> DVec3 {
        let a = v.to_array();
        let row = |r: &[i8; 3]| {
            // Exact: each row has one non-zero entry of +-1.
            let mut s = 0.0;
            for (k, &c) in r.iter().enumerate() {
                if c > 0 {
                    s += a[k];
                } else if c < 0 {
                    s -= a[k];
                }
            }
            s
        };
        DVec3::new(row(&m[0]), row(&m[1]), row(&m[2]))
    }

    fn transpose(&self) -> [[i8; 3]; 3] {
        let mut t = [[0i8; 3]; 3];
        for (i, row) in self.m.iter().enumerate() {
            for (j, &c) in row.iter().enumerate() {
                t[j][i] = c;
            }
        }
        t
    }

    fn det(&self) -> i8 {
        let m = &self.m;
        let c = cross(m[1], m[2]);
        m[0][0] * c[0] + m[0][1] * c[1] + m[0][2] * c[2]
    }

    /// Whether the frame is left-handed (a mirror of the world).
    pub fn is_left_handed(&self) -> bool {
        self.det() < 0
    }

    /// A point or direction of this frame in the world frame (positions keep their unit).
    pub fn vector(self, v: DVec3) -> DVec3 {
        Frame::apply(&self.m, v)
    }

    /// Inverse of [`Frame::vector`].
    pub fn vector_back(self, v: DVec3) -> DVec3 {
        Frame::apply(&self.transpose(), v)
    }

    /// A rotation of this frame in the world frame. For Unity's mirror of z this is
    /// `(x, y, z, w) -> (-x, -y, z, w)`; every preset maps the components by signed permutation.
    pub fn rotation(self, q: DQuat) -> DQuat {
        if self == Frame::RIGHT {
            return q;
        }
        if self == Frame::UNITY {
            return DQuat::from_xyzw(-q.x, -q.y, q.z, q.w);
        }
        // A rotation by angle a about axis n becomes one about M n by det(M) a.
        let s = self.det() as f64;
        let axis = self.vector(DVec3::new(q.x, q.y, q.z)) * s;
        DQuat::from_xyzw(axis.x, axis.y, axis.z, q.w)
    }

    /// Inverse of [`Frame::rotation`].
    pub fn rotation_back(self, q: DQuat) -> DQuat {
        if self == Frame::RIGHT || self == Frame::UNITY {
            return self.rotation(q);
        }
        let s = self.det() as f64;
        let axis = self.vector_back(DVec3::new(q.x, q.y, q.z)) * s;
        DQuat::from_xyzw(axis.x, axis.y, axis.z, q.w)
    }

    /// A yaw angle about the frame's up axis, as a yaw about world +y: mirrored frames turn the
    /// other way.
    pub fn yaw_deg(self, yaw: f64) -> f64 {
        if self.is_left_handed() {
            -yaw
        } else {
            yaw
        }
    }

    /// This frame's forward axis (the direction the head looks along), in its own coordinates.
    pub fn forward(self) -> DVec3 {
        self.vector_back(DVec3::NEG_Z)
    }

    /// This frame's up axis, in its own coordinates.
    pub fn up(self) -> DVec3 {
        self.vector_back(DVec3::Y)
    }

    /// A vector of frame `from` expressed in this frame's axes (exact).
    pub fn from_frame(self, from: Frame, v: DVec3) -> DVec3 {
        if self == from {
            v
        } else {
            self.vector_back(from.vector(v))
        }
    }

    /// A rotation of frame `from` expressed in this frame's axes.
    pub fn rotation_from_frame(self, from: Frame, q: DQuat) -> DQuat {
        if self == from {
            q
        } else {
            self.rotation_back(from.rotation(q))
        }
    }

    /// The preset name of this frame, if it is one (`right` for meshgaze's own).
    pub fn preset_name(&self) -> Option<&'static str> {
        PRESETS
            .iter()
            .map(|p| p.0)
            .find(|n| Frame::preset(n).as_ref() == Some(self))
    }

    /// How a scene or profile writes this frame: a preset name or an inline table.
    pub fn name(self) -> String {
        match self.preset_name() {
            Some(n) => n.to_string(),
            None => {
                let (up, fwd) = (self.up(), self.forward());
                let axis = axis_name;
                format!(
                    "{{ handedness = \"{}\", up = \"{}\", forward = \"{}\" }}",
                    if self.is_left_handed() {
                        "left"
                    } else {
                        "right"
                    },
                    axis(up),
                    axis(fwd)
                )
            }
        }
    }

    /// The "unknown frame" message listing the presets.
    pub fn unknown(name: &str) -> String {
        let names: Vec<String> = Frame::preset_names().map(|n| format!("\"{n}\"")).collect();
        format!(
            "unknown frame {name:?}: use a preset ({}) or {{ handedness = \"left\" | \"right\", up = \"+y\", forward = \"+z\" }}",
            names.join(", ")
        )
    }
}

impl Default for Frame {
    fn default() -> Self {
        Frame::RIGHT
    }
}

impl fmt::Debug for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Frame({})", self.name())
    }
}

impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

/// A frame as written: a preset name or `{ handedness, up, forward }`.
#[derive(Deserialize, Serialize)]
#[serde(untagged)]
enum FrameDoc {
    Preset(String),
    Axes(AxesDoc),
}

#[derive(Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct AxesDoc {
    handedness: String,
    up: String,
    forward: String,
}

impl Serialize for Frame {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.preset_name() {
            Some(n) => FrameDoc::Preset(n.to_string()).serialize(s),
            None => {
                let axis = axis_name;
                FrameDoc::Axes(AxesDoc {
                    handedness: if self.is_left_handed() {
                        "left"
                    } else {
                        "right"
                    }
                    .into(),
                    up: axis(self.up()),
                    forward: axis(self.forward()),
                })
                .serialize(s)
            }
        }
    }
}

impl<'de> Deserialize<'de> for Frame {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Frame, D::Error> {
        match FrameDoc::deserialize(d)? {
            FrameDoc::Preset(name) => {
                Frame::preset(&name).ok_or_else(|| serde::de::Error::custom(Frame::unknown(&name)))
            }
            FrameDoc::Axes(a) => {
                Frame::from_axes(&a.handedness, &a.up, &a.forward).map_err(serde::de::Error::custom)
            }
        }
    }
}

/// Length unit of the log's positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    #[default]
    M,
    Cm,
    Mm,
}

impl Units {
    /// Metres per log unit.
    pub fn to_metres(self) -> f64 {
        match self {
            Units::M => 1.0,
            Units::Cm => 1e-2,
            Units::Mm => 1e-3,
        }
    }

    /// The name a scene or profile uses for it.
    pub fn name(self) -> &'static str {
        match self {
            Units::M => "m",
            Units::Cm => "cm",
            Units::Mm => "mm",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn frames() -> Vec<Frame> {
        let mut v: Vec<Frame> = Frame::preset_names().filter_map(Frame::preset).collect();
        v.push(Frame::from_axes("right", "-y", "+z").unwrap());
        v.push(Frame::from_axes("left", "+x", "-y").unwrap());
        v
    }

    proptest! {
        /// Rotating in a frame then converting equals converting then rotating, in every frame.
        #[test]
        fn rotation_commutes_with_the_frame_change(
            ax in -1.0f64..1.0, ay in -1.0f64..1.0, az in -1.0f64..1.0, angle in -3.0f64..3.0,
            vx in -5.0f64..5.0, vy in -5.0f64..5.0, vz in -5.0f64..5.0,
        ) {
            let axis = DVec3::new(ax, ay, az);
            prop_assume!(axis.length() > 1e-3);
            let q = DQuat::from_axis_angle(axis.normalize(), angle);
            let v = DVec3::new(vx, vy, vz);
            for h in frames() {
                let a = h.vector(q * v);
                let b = h.rotation(q) * h.vector(v);
                prop_assert!((a - b).length() < 1e-9, "{h}");
                prop_assert!((h.rotation_back(h.rotation(q)) - q).length() < 1e-15);
                prop_assert_eq!(h.vector_back(h.vector(v)), v);
            }
        }
    }

    #[test]
    fn presets_map_their_axes_to_the_world() {
        let unreal = Frame::preset("unreal").unwrap();
        // Unreal: x forward, y right, z up.
        assert_eq!(unreal.vector(DVec3::X), DVec3::NEG_Z);
        assert_eq!(unreal.vector(DVec3::Y), DVec3::X);
        assert_eq!(unreal.vector(DVec3::Z), DVec3::Y);
        assert!(unreal.is_left_handed());
        let sr = Frame::preset("sranipal").unwrap();
        // SRanipal: x to the wearer's left, z forward.
        assert_eq!(sr.vector(DVec3::X), DVec3::NEG_X);
        assert_eq!(sr.vector(DVec3::Z), DVec3::NEG_Z);
        assert!(!sr.is_left_handed());
        assert_eq!(Frame::preset("unity"), Some(Frame::UNITY));
        assert_eq!(Frame::preset("openxr"), Some(Frame::RIGHT));
        assert_eq!(Frame::UNITY.forward(), DVec3::Z);
        assert_eq!(Frame::RIGHT.forward(), DVec3::NEG_Z);
        assert_eq!(unreal.up(), DVec3::Z);
        // SRanipal's x to the left is Unity's -x: the SDK's Unity conversion negates x.
        assert_eq!(
            Frame::UNITY.from_frame(sr, DVec3::new(1.0, 2.0, 3.0)),
            DVec3::new(-1.0, 2.0, 3.0)
        );
        assert!(Frame::from_axes("left", "+y", "+y").is_err());
        assert!(Frame::from_axes("up", "+y", "+z").is_err());
    }

    #[test]
    fn frames_read_and_write_as_presets_or_tables() {
        #[derive(Deserialize, Serialize)]
        struct S {
            f: Frame,
        }
        let s: S = toml::from_str("f = \"unreal\"").unwrap();
        assert_eq!(s.f, Frame::preset("unreal").unwrap());
        let s: S = toml::from_str("f = { handedness = \"right\", up = \"-y\", forward = \"+z\" }")
            .unwrap();
        assert_eq!(s.f.vector(DVec3::Y), DVec3::NEG_Y);
        let back: S = toml::from_str(&toml::to_string(&s).unwrap()).unwrap();
        assert_eq!(back.f, s.f);
        let e = toml::from_str::<S>("f = \"unreall\"")
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.contains("did not match") || e.contains("unknown frame"),
            "{e}"
        );
    }

    #[test]
    fn left_handed_yaw_turns_the_other_way() {
        let h = Frame::UNITY;
        let v = DVec3::new(0.0, 0.0, 1.0);
        let yaw = 30f64;
        let in_unity = DQuat::from_rotation_y(yaw.to_radians()) * v;
        let converted = DQuat::from_rotation_y(h.yaw_deg(yaw).to_radians()) * h.vector(v);
        assert!((h.vector(in_unity) - converted).length() < 1e-12);
    }
}

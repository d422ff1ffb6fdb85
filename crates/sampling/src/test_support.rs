//! Helpers shared by the unit tests.

use glam::{DQuat, DVec3, Vec3A};
use obvhs::triangle::Triangle;
use rand::Rng;
use rand_pcg::Pcg64Mcg;

/// `n` directions within `half_angle` (radians) of `axis`: eccentricity and roll uniform (not
/// uniform over the cap; the tests only need directions spread over the cone).
pub(crate) fn cone(rng: &mut Pcg64Mcg, axis: DVec3, half_angle: f64, n: usize) -> Vec<DVec3> {
    let align = DQuat::from_rotation_arc(DVec3::Z, axis.normalize());
    (0..n)
        .map(|_| {
            let e = rng.random::<f64>() * half_angle;
            let r = rng.random::<f64>() * std::f64::consts::TAU;
            align * DVec3::new(e.sin() * r.cos(), e.sin() * r.sin(), e.cos())
        })
        .collect()
}

/// The watertight ray/triangle test of Woop, Benthin and Wald (JCGT 2013, Fig. 4, back faces
/// not culled), one triangle at a time in scalar code: the distance of the hit of the ray
/// `o + t d` (in `f32`, as the casters round them) with `t >= 0`, or infinity. The distance is
/// the plane distance as obvhs' `Triangle::intersect` computes it. A test oracle for the lane
/// kernel and the traversal, written from the paper independently of them. Also returns
/// whether the ray sees the triangle's front (`(v1 - v0) x (v2 - v0)` against the ray).
pub(crate) fn watertight(tri: &Triangle, o: DVec3, d: DVec3) -> (f32, bool) {
    let (o, d) = (Vec3A::from(o.as_vec3()), Vec3A::from(d.as_vec3()));
    let abs = d.abs();
    let kz = abs.max_position();
    let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
    if d[kz] < 0.0 {
        std::mem::swap(&mut kx, &mut ky);
    }
    let (sx, sy) = (d[kx] / d[kz], d[ky] / d[kz]);
    let shear = |v: Vec3A| {
        let p = v - o;
        (p[kx] - sx * p[kz], p[ky] - sy * p[kz])
    };
    let (a, b, c) = (shear(tri.v0), shear(tri.v1), shear(tri.v2));
    let edges = |a: (f32, f32), b: (f32, f32), c: (f32, f32)| {
        [
            c.0 * b.1 - c.1 * b.0,
            a.0 * c.1 - a.1 * c.0,
            b.0 * a.1 - b.1 * a.0,
        ]
    };
    let mut e = edges(a, b, c).map(f64::from);
    if e.contains(&0.0) {
        let wide = |p: (f32, f32)| (f64::from(p.0), f64::from(p.1));
        let (a, b, c) = (wide(a), wide(b), wide(c));
        e = [
            c.0 * b.1 - c.1 * b.0,
            a.0 * c.1 - a.1 * c.0,
            b.0 * a.1 - b.1 * a.0,
        ];
    }
    let outside = e.iter().any(|&x| x < 0.0) && e.iter().any(|&x| x > 0.0);
    if outside || e[0] + e[1] + e[2] == 0.0 {
        return (f32::INFINITY, false);
    }
    let n = (tri.v0 - tri.v1).cross(tri.v2 - tri.v0);
    let inv_det = 1.0 / n.dot(d);
    let t = n.dot(tri.v0 - o) * inv_det;
    let front = (tri.v1 - tri.v0).cross(tri.v2 - tri.v0).dot(d) < 0.0;
    if inv_det != 0.0 && t >= 0.0 {
        (t, front)
    } else {
        (f32::INFINITY, false)
    }
}

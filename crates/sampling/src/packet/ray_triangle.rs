//! The ray/triangle test: watertight (Woop, Benthin and Wald, "Watertight Ray/Triangle
//! Intersection", JCGT 2(1), 2013), eight triangles of a leaf run at a time.
//!
//! The ray is permuted and sheared so that it runs along +z from the origin (Sec. 3: `kz` the
//! axis of the largest direction component, `kx`, `ky` the others, swapped where `d[kz] < 0`
//! to keep the winding, and `Sx = d[kx] / d[kz]`, `Sy = d[ky] / d[kz]`); each vertex is
//! transformed on its own, so faces that share an edge compute its 2-D edge function `U`,
//! `V` or `W` from the same two points, bit for bit, with opposite signs. Where one of them
//! rounds to exactly zero the three are recomputed in double precision, where the products of
//! two `f32` are exact and so is the sign of their difference. A ray therefore lies inside
//! (or on the boundary of) at least one of two faces sharing an edge it crosses: it cannot
//! slip between them. Back faces are hit too (the paper's culling-off variant: all of `U`,
//! `V`, `W` of one sign, `det = U + V + W` not zero).
//!
//! The distance of a hit is the plane distance `t = (n . (v0 - o)) / (n . d)`,
//! `n = (v0 - v1) x (v2 - v0)`, rounded exactly as obvhs' Möller-Trumbore test computes it (no
//! fused multiply-add, glam's operand order), and accepted for `t` in `[0, tmax)`: the
//! distances, and the handling of a ray that starts on the surface (`t` rounding to either
//! side of 0), are those of [`crate::reference::CwbvhCaster`]; only the inside/outside
//! decision differs.

use meshgaze_core::lanes::{Lanes, LANES};

use super::layout::{run_id, FLOATS, RUN, WINDOW};

/// The per-ray constants of the watertight test: the axes `[kx, ky, kz]` and the shear
/// `[Sx, Sy] = [d[kx] / d[kz], d[ky] / d[kz]]` (Woop et al., Sec. 3, Fig. 4; the paper's `Sz`
/// only scales the distance, which is computed as a plane distance here).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Shear {
    pub(super) k: [u8; 3],
    pub(super) s: [f32; 2],
}

impl Shear {
    /// The permutation and shear of direction `d`.
    pub(super) fn new(d: [f32; 3]) -> Shear {
        let a = [d[0].abs(), d[1].abs(), d[2].abs()];
        let kz = if a[0] > a[1] {
            if a[0] > a[2] {
                0
            } else {
                2
            }
        } else if a[1] > a[2] {
            1
        } else {
            2
        };
        let (mut kx, mut ky) = ((kz + 1) % 3, (kz + 2) % 3);
        if d[kz] < 0.0 {
            std::mem::swap(&mut kx, &mut ky);
        }
        Shear {
            k: [kx as u8, ky as u8, kz as u8],
            s: [d[kx] / d[kz], d[ky] / d[kz]],
        }
    }
}

/// One ray, broadcast to all lanes, for the single-ray traversal and the triangle test.
#[derive(Clone, Copy, Debug)]
pub(super) struct LaneRay<L: Lanes> {
    pub(super) o: [L::F; 3],
    pub(super) d: [L::F; 3],
    /// `safe_inverse` of `d`, for the slab tests.
    pub(super) inv: [L::F; 3],
    /// `[Sx, Sy]` of [`Shear`].
    pub(super) shear: [L::F; 2],
    /// `[kx, ky, kz]` of [`Shear`].
    pub(super) k: [usize; 3],
    /// The origin's `[kx, ky, kz]` coordinates.
    pub(super) o_k: [L::F; 3],
}

impl<L: Lanes> LaneRay<L> {
    #[inline(always)]
    pub(super) fn new(l: L, o: [f32; 3], d: [f32; 3], inv: [f32; 3], shear: &Shear) -> Self {
        LaneRay {
            o: splat3(l, o),
            d: splat3(l, d),
            inv: splat3(l, inv),
            shear: [l.splat(shear.s[0]), l.splat(shear.s[1])],
            k: shear.k.map(usize::from),
            o_k: splat3(l, shear.k.map(|k| o[usize::from(k)])),
        }
    }
}

/// Bits of lanes where some edge function is negative, where some is positive, and where
/// `det = U + V + W` is zero.
struct Signs {
    neg: u32,
    pos: u32,
    flat: u32,
}

/// The watertight test of one ray against the run of `m` triangles from `slot`, keeping the
/// closest hit in `[0, tmax]` in `(tmax, prim)` by the tie rule of [`closest_lane`], so that
/// the result does not depend on the order in which triangles are tested.
#[inline(always)]
pub(super) fn tri_run<L: Lanes>(
    l: L,
    tris: &[f32],
    slot: usize,
    m: usize,
    ray: &LaneRay<L>,
    tmax: &mut f32,
    prim: &mut u32,
) {
    debug_assert!((1..=RUN).contains(&m));
    let m = m.min(RUN);
    let run: &[f32; WINDOW] = tris[FLOATS * slot..][..WINDOW]
        .try_into()
        .expect("a slice of WINDOW values");
    let lanes = (1u32 << m) - 1;
    let (a, b, c) = (
        sheared(l, run, m, ray, 0),
        sheared(l, run, m, ray, 1),
        sheared(l, run, m, ray, 2),
    );
    // The scaled barycentric coordinates, Eq. (4) of the paper.
    let u = c.0 * b.1 - c.1 * b.0;
    let v = a.0 * c.1 - a.1 * c.0;
    let w = b.0 * a.1 - b.1 * a.0;
    // Where none is zero, the signs are the sign bits, and `det` (a sum of one sign) is not
    // zero.
    let (any_neg, all_neg) = l.sign_bits(u, v, w);
    let mut signs = Signs {
        neg: any_neg,
        pos: !all_neg,
        flat: 0,
    };
    let on_edge = l.any_zero(u, v, w) & lanes;
    if on_edge != 0 {
        let p = [
            (l.to_array(a.0), l.to_array(a.1)),
            (l.to_array(b.0), l.to_array(b.1)),
            (l.to_array(c.0), l.to_array(c.1)),
        ];
        exact_signs(on_edge, p, &mut signs);
    }
    let inside = lanes & !(signs.neg & signs.pos) & !signs.flat;
    if inside == 0 {
        return;
    }
    let (t, inv_det) = plane_distance(l, run, m, ray);
    let zero = l.splat(0.0);
    let valid = l.ne(inv_det, zero) & l.ge(t, zero) & l.le(t, l.splat(*tmax));
    let ok = inside & valid;
    if ok == 0 {
        return;
    }
    // `n` is the reverse of the winding normal: `n . d > 0` for a front face.
    let front = l.lt(zero, inv_det);
    closest_lane(ok, front, &l.to_array(t), tris, slot, m, tmax, prim);
}

/// Recomputes the signs of the lanes of `lanes` from the sheared vertices `p` in double
/// precision (Woop et al., Sec. 3, the fallback for `U`, `V` or `W` exactly zero).
#[cold]
#[inline(never)]
fn exact_signs(lanes: u32, p: [([f32; LANES], [f32; LANES]); 3], signs: &mut Signs) {
    let mut rest = lanes;
    while rest != 0 {
        let i = rest.trailing_zeros() as usize;
        rest &= rest - 1;
        let [a, b, c] = p.map(|(x, y)| (f64::from(x[i]), f64::from(y[i])));
        let e = [
            c.0 * b.1 - c.1 * b.0,
            a.0 * c.1 - a.1 * c.0,
            b.0 * a.1 - b.1 * a.0,
        ];
        let bit = 1u32 << i;
        let set = |m: &mut u32, on: bool| *m = (*m & !bit) | if on { bit } else { 0 };
        set(&mut signs.neg, e.iter().any(|&x| x < 0.0));
        set(&mut signs.pos, e.iter().any(|&x| x > 0.0));
        set(&mut signs.flat, e[0] + e[1] + e[2] == 0.0);
    }
}

/// `(n . (v0 - o)) / (n . d)` per lane, with `n = (v0 - v1) x (v2 - v0)`, in the operations and
/// order of obvhs' `Triangle::intersect` (glam's `cross` and `dot`, a reciprocal then a
/// product), and the reciprocal `1 / (n . d)`, which obvhs requires to be non-zero.
#[inline(always)]
fn plane_distance<L: Lanes>(l: L, run: &[f32; WINDOW], m: usize, ray: &LaneRay<L>) -> (L::F, L::F) {
    let v0 = vertex(l, run, m, 0);
    let v1 = vertex(l, run, m, 1);
    let v2 = vertex(l, run, m, 2);
    let e1 = [v0[0] - v1[0], v0[1] - v1[1], v0[2] - v1[2]];
    let e2 = [v2[0] - v0[0], v2[1] - v0[1], v2[2] - v0[2]];
    let n = cross::<L>(e1, e2);
    let c = [v0[0] - ray.o[0], v0[1] - ray.o[1], v0[2] - ray.o[2]];
    let inv_det = l.splat(1.0) / dot::<L>(n, ray.d);
    (dot::<L>(n, c) * inv_det, inv_det)
}

/// Block `k` (of the `FLOATS` blocks) of a run of `m` triangles.
#[inline(always)]
fn block<L: Lanes>(l: L, run: &[f32; WINDOW], m: usize, k: usize) -> L::F {
    debug_assert!(k < FLOATS && m <= RUN);
    l.load_at(run, k * m)
}

/// Vertex `v` of a run of `m` triangles.
#[inline(always)]
fn vertex<L: Lanes>(l: L, run: &[f32; WINDOW], m: usize, v: usize) -> [L::F; 3] {
    [
        block(l, run, m, 3 * v),
        block(l, run, m, 3 * v + 1),
        block(l, run, m, 3 * v + 2),
    ]
}

/// Vertex `v` of a run relative to the ray's origin, permuted and sheared: (Ax, Ay) of
/// Woop et al., Sec. 3.
#[inline(always)]
fn sheared<L: Lanes>(
    l: L,
    run: &[f32; WINDOW],
    m: usize,
    ray: &LaneRay<L>,
    v: usize,
) -> (L::F, L::F) {
    // Axes are 0..3; the mask tells the compiler so, which lets it drop the loads' bounds
    // checks (a block index stays below `FLOATS`).
    let [kx, ky, kz] = [ray.k[0] & 3, ray.k[1] & 3, ray.k[2] & 3];
    let z = block(l, run, m, 3 * v + kz) - ray.o_k[2];
    (
        (block(l, run, m, 3 * v + kx) - ray.o_k[0]) - ray.shear[0] * z,
        (block(l, run, m, 3 * v + ky) - ray.o_k[1]) - ray.shear[1] * z,
    )
}

#[inline(always)]
fn splat3<L: Lanes>(l: L, v: [f32; 3]) -> [L::F; 3] {
    [l.splat(v[0]), l.splat(v[1]), l.splat(v[2])]
}

/// Marks a back face's id in a ray's running closest hit ([`closest_lane`]); never set in an id
/// the casts return (ids are below `2^30`).
pub(super) const BACK: u32 = 1 << 31;

/// The id a cast returns for a running closest hit `prim`: without its [`BACK`] mark.
#[inline(always)]
pub(super) fn hit_id(prim: u32) -> u32 {
    if prim == u32::MAX {
        prim
    } else {
        prim & !BACK
    }
}

/// Takes the best of the lanes of `ok` (distances `ts`, front faces `front`) of the run of `m`
/// from `slot` if better than `(tmax, prim)`. The tie rule: the smaller distance; at equal
/// distances (a ray through an edge or vertex shared by faces) a front face before a back face;
/// then the smaller id. The order is total, so the closest hit is the same whatever order
/// the tree and the traversal test triangles in; `prim` holds the id with [`BACK`] set for a
/// back face, which orders them so.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn closest_lane(
    mut ok: u32,
    front: u32,
    ts: &[f32; RUN],
    tris: &[f32],
    slot: usize,
    m: usize,
    tmax: &mut f32,
    prim: &mut u32,
) {
    while ok != 0 {
        let i = ok.trailing_zeros() as usize;
        ok &= ok - 1;
        let id = run_id(tris, slot, m, i) | if front >> i & 1 == 1 { 0 } else { BACK };
        if ts[i] < *tmax || (ts[i] == *tmax && id < *prim) {
            *tmax = ts[i];
            *prim = id;
        }
    }
}

#[inline(always)]
fn cross<L: Lanes>(a: [L::F; 3], b: [L::F; 3]) -> [L::F; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `(x + y) + z`, the summation order of glam's `Vec3A::dot` (which obvhs uses).
#[inline(always)]
fn dot<L: Lanes>(a: [L::F; 3], b: [L::F; 3]) -> L::F {
    (a[0] * b[0] + a[1] * b[1]) + a[2] * b[2]
}

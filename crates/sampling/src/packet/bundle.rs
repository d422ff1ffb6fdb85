//! A bundle of rays from one origin, loaded for the packet descent: Morton order, per-ray
//! constants (inverse directions, watertight shear), and the packet's box tests (eight rays
//! of a group against one box, one group's range of directions against eight boxes).

use glam::DVec3;
use meshgaze_core::lanes::Lanes;
use meshgaze_core::morton::morton2;

use super::layout::{Node, EMPTY, W};
use super::ray_triangle::{hit_id, LaneRay, Shear};
use super::MAX_PACKET;

/// Rays per lane group in the packet's box tests.
pub(super) const GL: usize = meshgaze_core::lanes::LANES;
pub(super) const GROUPS: usize = MAX_PACKET / GL;

/// Side of the grid of [`morton_order`] (16 cells), and half of it.
const GRID: u32 = 16;
const HALF_GRID: f32 = (GRID / 2) as f32;
/// Morton codes of a `GRID` x `GRID` grid, and one more for the counting sort.
const CELLS: usize = (GRID * GRID) as usize;

/// Direction components below this magnitude get the inverse `HUGE` (see [`safe_inverse`]).
const TINY: f32 = 1e-20;
/// About `1 / TINY`.
const HUGE: f32 = 1e20;

/// `1 / x`, kept finite for (near-)zero `x` so that slab distances never become NaN. The clamp
/// is only reached by rays within `TINY` of axis-parallel, for which it is conservative.
/// Written without branches, so that loops over it vectorise.
#[inline(always)]
fn safe_inverse(x: f32) -> f32 {
    let inv = 1.0 / x;
    if x.abs() < TINY {
        HUGE.copysign(x)
    } else {
        inv
    }
}

/// A bundle's rays in Morton order (see [`morton_order`]), coordinate by coordinate and in
/// groups of `GL`.
pub(super) struct Bundle {
    pub(super) n: usize,
    pub(super) full: u128,
    /// Caller's index of each ray.
    src: [u8; MAX_PACKET],
    pub(super) o: [f32; 3],
    /// Directions per axis.
    pub(super) d: [[f32; MAX_PACKET]; 3],
    /// Each ray's watertight-test constants.
    shear: [Shear; MAX_PACKET],
    /// Mean direction, to order children front to back.
    pub(super) axis: [f32; 3],
    /// Per axis, whether every ray has a non-negative direction (`Some(true)`), every ray a
    /// negative one (`Some(false)`), or both occur: with one sign, each group test knows its
    /// entry and exit planes in advance.
    signs: Option<[bool; 3]>,
    /// Per group, the least and greatest `inv` of its rays per axis.
    ranges: [[[f32; 3]; 2]; GROUPS],
    pub(super) inv: [[[f32; GL]; GROUPS]; 3],
    pub(super) tmax: [[f32; GL]; GROUPS],
    pub(super) prim: [u32; MAX_PACKET],
    /// Scratch for [`morton_order`]: cells and the directions in the caller's order.
    cells: [u8; MAX_PACKET],
    dirs: [[f32; MAX_PACKET]; 3],
}

impl Bundle {
    pub(super) fn empty() -> Bundle {
        Bundle {
            n: 0,
            full: 0,
            src: [0; MAX_PACKET],
            o: [0.0; 3],
            d: [[1.0; MAX_PACKET]; 3],
            shear: [Shear::default(); MAX_PACKET],
            axis: [0.0; 3],
            signs: None,
            ranges: [[[1.0; 3]; 2]; GROUPS],
            inv: [[[1.0; GL]; GROUPS]; 3],
            tmax: [[-1.0; GL]; GROUPS],
            prim: [u32::MAX; MAX_PACKET],
            cells: [0; MAX_PACKET],
            dirs: [[1.0; MAX_PACKET]; 3],
        }
    }

    /// Loads a bundle (`dirs.len() <= MAX_PACKET`) whose hits are sought within `t <= tmax`,
    /// overwriting only what it uses.
    #[inline(always)]
    pub(super) fn load(&mut self, origin: DVec3, dirs: &[DVec3], tmax: f32) {
        let n = dirs.len();
        debug_assert!((1..=MAX_PACKET).contains(&n));
        self.n = n;
        self.full = if n == MAX_PACKET {
            !0
        } else {
            (1u128 << n) - 1
        };
        self.o = origin.as_vec3().to_array();
        for (i, d) in dirs.iter().enumerate() {
            let d = d.as_vec3();
            (self.dirs[0][i], self.dirs[1][i], self.dirs[2][i]) = (d.x, d.y, d.z);
        }
        let axis = morton_order(dirs, &self.dirs, &mut self.src[..n], &mut self.cells[..n]);
        self.axis = axis.as_vec3().to_array();
        let groups = n.div_ceil(GL);
        for a in 0..3 {
            for (k, &i) in self.src[..n].iter().enumerate() {
                self.d[a][k] = self.dirs[a][i as usize];
            }
            // Lanes past the end repeat the last ray, so that group ranges and signs stay
            // those of real rays.
            let last = self.d[a][n - 1];
            self.d[a][n..groups * GL].fill(last);
            for (inv, &d) in self.inv[a][..groups]
                .iter_mut()
                .flatten()
                .zip(&self.d[a][..groups * GL])
            {
                *inv = safe_inverse(d);
            }
        }
        for k in 0..n {
            self.shear[k] = Shear::new([self.d[0][k], self.d[1][k], self.d[2][k]]);
        }
        self.load_ranges(groups);
        for (k, t) in self.tmax[..groups].iter_mut().flatten().enumerate() {
            // Lanes past the end of the last group can never hit.
            *t = if k < n { tmax } else { -1.0 };
        }
        self.prim[..n].fill(u32::MAX);
    }

    /// The per-group ranges of inverse directions, and the common signs.
    #[inline(always)]
    fn load_ranges(&mut self, groups: usize) {
        let (mut pos, mut neg) = ([true; 3], [true; 3]);
        for g in 0..groups {
            for a in 0..3 {
                let v = &self.inv[a][g];
                let (lo, hi) = v
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &x| {
                        (l.min(x), h.max(x))
                    });
                self.ranges[g][0][a] = lo;
                self.ranges[g][1][a] = hi;
                pos[a] &= lo >= 0.0;
                neg[a] &= hi < 0.0;
            }
        }
        self.signs = (0..3)
            .all(|a| pos[a] || neg[a])
            .then_some([pos[0], pos[1], pos[2]]);
    }

    /// Ray `k`, broadcast, for the single-ray traversal.
    #[inline(always)]
    pub(super) fn ray<L: Lanes>(&self, l: L, k: usize) -> LaneRay<L> {
        let (g, i) = (k / GL, k % GL);
        LaneRay::new(
            l,
            self.o,
            [self.d[0][k], self.d[1][k], self.d[2][k]],
            [self.inv[0][g][i], self.inv[1][g][i], self.inv[2][g][i]],
            &self.shear[k],
        )
    }

    pub(super) fn write_back(&self, out: &mut [(u32, f32)]) {
        for k in 0..self.n {
            let prim = self.prim[k];
            let t = if prim == u32::MAX {
                f32::INFINITY
            } else {
                self.tmax[k / GL][k % GL]
            };
            out[self.src[k] as usize] = (hit_id(prim), t);
        }
    }

    /// For each child of `node`, the rays of `mask` that enter its box before their closest
    /// hit so far. Each group of rays is first tested against all children at once through its
    /// range of inverse directions ([`Bundle::range_test`]), which rules out most (child,
    /// group) pairs without changing any mask; the others get the exact test, ray by ray.
    #[inline(always)]
    pub(super) fn node_masks<L: Lanes>(&self, l: L, node: &Node, mask: u128) -> [u128; W] {
        let p = &node.planes;
        let bits = mask.to_le_bytes();
        // The planes relative to the origin, as the exact test computes them.
        let mut rel = [[0.0f32; W]; 6];
        for (k, rel) in rel.iter_mut().enumerate() {
            for (x, &v) in rel.iter_mut().zip(&p[k]) {
                *x = v - self.o[k % 3];
            }
        }
        let mut children = 0u32;
        for (c, &r) in node.child.iter().enumerate() {
            children |= u32::from(r != EMPTY) << c;
        }
        let mut m = [[0u8; GROUPS]; W];
        for (g, &b) in bits.iter().enumerate() {
            if b == 0 {
                continue;
            }
            let mut cand = children & self.range_test(l, &rel, g);
            while cand != 0 {
                let c = cand.trailing_zeros() as usize;
                cand &= cand - 1;
                let lo = [rel[0][c], rel[1][c], rel[2][c]];
                let hi = [rel[3][c], rel[4][c], rel[5][c]];
                m[c][g] = b & match self.signs {
                    Some(pos) => {
                        // Entry and exit planes per axis, the same for every ray.
                        let mut near = [0.0; 3];
                        let mut far = [0.0; 3];
                        for a in 0..3 {
                            (near[a], far[a]) = if pos[a] {
                                (lo[a], hi[a])
                            } else {
                                (hi[a], lo[a])
                            };
                        }
                        self.group_test::<L, true>(l, g, near, far) as u8
                    }
                    None => self.group_test::<L, false>(l, g, lo, hi) as u8,
                };
            }
        }
        let mut out = [0u128; W];
        for (o, m) in out.iter_mut().zip(&m) {
            *o = u128::from_le_bytes(*m);
        }
        out
    }

    /// The children (planes `rel`, relative to the origin) that some ray of group `g` may enter
    /// before its closest hit: a slab test of each box against the group's range of inverse
    /// directions and its largest `tmax`. A ray's distances to a plane lie between those of the
    /// ends of the range (products round monotonically), so no child it rejects has a ray of
    /// the group entering it.
    #[inline(always)]
    fn range_test<L: Lanes>(&self, l: L, rel: &[[f32; W]; 6], g: usize) -> u32 {
        let [ilo, ihi] = self.ranges[g];
        let tm = self.tmax[g]
            .iter()
            .fold(f32::NEG_INFINITY, |a, &b| if b > a { b } else { a });
        let mut t0 = l.splat(0.0);
        let mut t1 = l.splat(tm);
        for a in 0..3 {
            let (lo, hi) = (l.splat(ilo[a]), l.splat(ihi[a]));
            let (p, q) = (l.load(&rel[a]), l.load(&rel[a + 3]));
            let (near, far) = match self.signs {
                Some(pos) => {
                    let (n, f) = if pos[a] { (p, q) } else { (q, p) };
                    (l.min(n * lo, n * hi), l.max(f * lo, f * hi))
                }
                None => (
                    l.min(l.min(p * lo, p * hi), l.min(q * lo, q * hi)),
                    l.max(l.max(p * lo, p * hi), l.max(q * lo, q * hi)),
                ),
            };
            t0 = l.max(t0, near);
            t1 = l.min(t1, far);
        }
        l.le(t0, t1)
    }

    /// Slab test of a box against the rays of group `g`: with `ORDERED`, `a` and `b` are the
    /// entry and exit planes, else the box's min and max corners, relative to the origin.
    #[inline(always)]
    pub(super) fn group_test<L: Lanes, const ORDERED: bool>(
        &self,
        l: L,
        g: usize,
        a: [f32; 3],
        b: [f32; 3],
    ) -> u32 {
        let zero = l.splat(0.0);
        let (ix, iy, iz) = (
            l.load(&self.inv[0][g]),
            l.load(&self.inv[1][g]),
            l.load(&self.inv[2][g]),
        );
        let (x0, x1) = (l.splat(a[0]) * ix, l.splat(b[0]) * ix);
        let (y0, y1) = (l.splat(a[1]) * iy, l.splat(b[1]) * iy);
        let (z0, z1) = (l.splat(a[2]) * iz, l.splat(b[2]) * iz);
        let tmax = l.load(&self.tmax[g]);
        let (tn, tf) = if ORDERED {
            (
                l.max(l.max(x0, y0), l.max(z0, zero)),
                l.min(l.min(x1, y1), l.min(z1, tmax)),
            )
        } else {
            (
                l.max(
                    l.max(l.min(x0, x1), l.min(y0, y1)),
                    l.max(l.min(z0, z1), zero),
                ),
                l.min(
                    l.min(l.max(x0, x1), l.max(y0, y1)),
                    l.min(l.max(z0, z1), tmax),
                ),
            )
        };
        l.le(tn, tf)
    }
}

/// Orders the indices of `dirs` (into `order`) by cell of a `GRID` x `GRID` grid, in Morton
/// order, over the plane across their mean direction, so that consecutive rays take similar
/// paths through the tree. `cells` is scratch. Returns the mean direction.
fn morton_order(
    dirs: &[DVec3],
    f32_dirs: &[[f32; MAX_PACKET]; 3],
    order: &mut [u8],
    cells: &mut [u8],
) -> DVec3 {
    let n = dirs.len();
    debug_assert!(n <= MAX_PACKET && order.len() == n && cells.len() == n);
    let axis = dirs.iter().copied().sum::<DVec3>().normalize_or(dirs[0]);
    let (bx, by) = axis.any_orthonormal_pair();
    let (bx, by) = (bx.as_vec3(), by.as_vec3());
    let [dx, dy, dz] = f32_dirs;
    let mut xs = [0.0f32; MAX_PACKET];
    let mut ys = [0.0f32; MAX_PACKET];
    let mut r2 = 0.0f32;
    for i in 0..n {
        let (x, y) = (
            dx[i] * bx.x + dy[i] * bx.y + dz[i] * bx.z,
            dx[i] * by.x + dy[i] * by.y + dz[i] * by.z,
        );
        (xs[i], ys[i]) = (x, y);
        r2 = r2.max(x * x + y * y);
    }
    // Cells over the square that holds every ray's projection.
    let scale = HALF_GRID / r2.sqrt().max(f32::MIN_POSITIVE);
    let mut count = [0u8; CELLS + 1];
    for (cell, (&x, &y)) in cells.iter_mut().zip(xs.iter().zip(&ys)) {
        let q = |v: f32| ((v * scale + HALF_GRID) as u32).min(GRID - 1);
        *cell = morton2(q(x), q(y)) as u8;
        count[*cell as usize + 1] += 1;
    }
    for c in 1..=CELLS {
        count[c] += count[c - 1];
    }
    for (i, &cell) in cells.iter().enumerate() {
        order[count[cell as usize] as usize] = i as u8;
        count[cell as usize] += 1;
    }
    axis
}

//! HCD in heat mode: the Gaussian of geodesic distance of Eq. 9 realised as the surface heat
//! kernel. On a surface, heat diffusing for time t from a point spreads as
//! `exp(-d^2 / (4 t)) / (4 pi t)` to leading order in the geodesic distance d, so with
//! t = sigma^2 / 2 it is Eq. 9's Gaussian divided by its 2-D integral 2 pi sigma^2 on a flat
//! surface; near boundaries, on thin or small parts the Gaussian's mass is smaller while heat's
//! stays 1, and each hit's heat is scaled by its own kernel mass (`kernel_mass`). Heat flows
//! only along the surface (through the cotangent Laplacian's entries, with a vertex shared by
//! two components split in two), so it never crosses a gap between parts that touch only in
//! space.
//!
//! Discretisation: linear finite elements on the vertices: cotangent Laplacian `L` (stiffness;
//! Pinkall and Polthier 1993) and lumped barycentric mass `M` (as in Meyer et al. 2003 and the
//! heat method of Crane et al. 2013). The propagator `exp(-t M^-1 L)` is approximated by a
//! polynomial in the resolvent `R = (M + tau L)^-1 M` (a "restricted-denominator" rational
//! approximation, Moret and Novati 2004): `exp(-t lambda) ~ p(1 / (1 + tau lambda))`,
//! `p(r) = r q(r)`, `q` of degree
//! `steps - 1`. Every application of `R` is one solve with the same matrix, so one sparse
//! Cholesky factorisation of `M + tau L` serves all `steps` solves, exactly like `steps`
//! backward-Euler steps (which are the special case `p(r) = r^steps`, `tau = t / steps`), but the
//! fitted `p` is far more accurate for the same cost: relative L2 error of the flat-plane kernel
//! 2.5 % with 4 solves and 0.37 % with 6, against 16 % and 11 % for 4 and 6 backward-Euler steps
//! (see `resolvent_polynomial`). Measured on a 200 x 200 grid, one hit, against
//! `exp(-d^2 / (2 sigma^2))` within 4 sigma: largest error 3.1 % of the peak with 4 solves, 0.8 %
//! with 6 (the mesh's own floor is about 0.7 %), against 32 % and 19 % for backward Euler, whose
//! peak is `n / (n - 1)` times too high.
//!
//! Cost: the factorisation dominates. The vertices are ordered by geometric nested dissection
//! (`nested_dissection`, its halves ordered in parallel: less fill and a faster factorisation
//! than AMD on large meshes), and only the faces within `SUPPORT_SIGMAS` sigma of a hit (in
//! space, a superset of the geodesic ball) are solved for (`support`) when those are at most
//! half the mesh (dense hits rule that out at once). The factorisation runs on one thread while
//! the kernel masses (`kernel_mass`) are found on the others. Release build, 2 shared cores,
//! a 22-subject VCS recording (hits on 91% and 70% of the faces), 4 steps: 0.6-0.7 s for 269 k
//! faces, 2.4 s for 1.07 M faces (peak memory 0.7 GiB for the whole process) on the faster of
//! the machines in `docs/performance.md`, about twice that on the slower.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::perm::PermRef;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, LltRef, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Side};
use glam::DVec3;
use kiddo::{ImmutableKdTree, SquaredEuclidean};
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;

/// Largest |cot| a face may contribute to `L`. A sliver with a larger one has its whole 3x3
/// stiffness scaled down to this bound: the sum stays positive semi-definite and the matrix
/// stays well conditioned.
const COT_CAP: f64 = 1e4;

/// faer runs single-threaded: its parallel factorisation rounds differently with the number of
/// threads, and on two cores it was no faster. The result then does not depend on the thread
/// count.
const FAER_PAR: faer::Par = faer::Par::Seq;

/// Iteration bound of the conjugate-gradient fallback.
const CG_MAX_ITERATIONS: usize = 5000;

/// Faces whose doubled area is at most this fraction of their longest edge squared (angles of
/// about 1e-12 rad), or that repeat a vertex, are degenerate: they get neither stiffness nor
/// mass.
const DEGENERATE_RATIO: f64 = 1e-12;

/// Eq. 9 with the Gaussian of geodesic distance realised as the surface heat kernel,
/// t = sigma^2/2.
///
/// `face_values` is S_raw per face (Eq. 8, hit counts as f64; missing or non-finite entries count
/// as 0) and `sigma_abs` sigma_2 in mesh units (`params.sigma * aabb_diagonal`). The result is
/// per-face S_diff on Eq. 9's scale, `sum_c S_raw(c) exp(-d^2 / (2 sigma^2))`: the heat from
/// each hit carries the Gaussian's mass around it (`kernel_mass`; on a flat surface its 2-D
/// integral 2 pi sigma^2), so that one hit peaks at about 1 on its own face, on open surfaces
/// and also at boundaries, on thin tubes and on parts smaller than the kernel. On a flat
/// surface the total `sum_f S_diff(f) area(f)` is `2 pi sigma^2 * sum_c S_raw(c)`. Unlike Eq. 9
/// the kernel is not cut at 3 sigma (heat has no hard front; beyond it the Gaussian is below
/// 1.1 % of its peak).
///
/// Each face's S_raw goes to its three vertices (1/3 each), diffuses for t = sigma^2 / 2 with
/// `steps` solves (1 to 32; 4 is a good default, 6 is more accurate for 50 % more solve time)
/// of one Cholesky factorisation (see the module doc), and each face reads the mean of its
/// three vertex values. Degenerate faces carry no area or stiffness; they read their vertices
/// like any other face (0 where they form a component of their own), and mass put on a vertex
/// with no area is dropped. Values are clamped at 0: from 5 steps on the fit rings slightly
/// below 0 in the far tail (-3e-4 of the peak).
pub fn heat_diffuse(
    mesh: &Mesh,
    topology: &Topology,
    face_values: &[f64],
    sigma_abs: f64,
    steps: u32,
) -> Vec<f64> {
    diffuse_with(
        mesh,
        topology,
        true,
        face_values,
        sigma_abs,
        Integrator::Fitted((steps as usize).clamp(1, MAX_STEPS)),
    )
}

/// [`heat_diffuse`] with the previous kernel mass ([`kernel_mass_fine`]: cells of side sigma / 4,
/// 16 times the work with dense hits): the reference for benchmarks and tests.
#[doc(hidden)]
pub fn heat_diffuse_reference(
    mesh: &Mesh,
    topology: &Topology,
    face_values: &[f64],
    sigma_abs: f64,
    steps: u32,
) -> Vec<f64> {
    diffuse_with_mass(
        mesh,
        topology,
        true,
        face_values,
        sigma_abs,
        Integrator::Fitted((steps as usize).clamp(1, MAX_STEPS)),
        KernelMass::Fine,
    )
}

/// How [`diffuse_with_mass`] finds each hit's kernel mass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum KernelMass {
    /// [`kernel_mass`].
    Coarse,
    /// [`kernel_mass_fine`].
    Fine,
}

/// More solves than this buy nothing: the fit is then far below the mesh's own error.
const MAX_STEPS: usize = 32;

/// Heat is only solved for on faces within this many sigma of a hit in space (see
/// [`support`]). The Gaussian there is 1.5e-8 of its peak; cutting there changed no value by
/// more than 1e-6 of the peak in the tests (the fitted kernel's tail decays exponentially, not
/// like a Gaussian, so a much tighter cut would show).
const SUPPORT_SIGMAS: f64 = 6.0;

/// A support larger than this fraction of the faces is not worth finding: solve everywhere.
const SUPPORT_MAX_FRACTION: f64 = 0.5;

/// How `exp(-t M^-1 L)` is approximated; both use `n` solves of one factorisation.
#[derive(Debug, Clone, Copy)]
enum Integrator {
    /// The fitted resolvent polynomial of [`resolvent_polynomial`].
    Fitted(usize),
    /// `n` backward-Euler steps of `t / n` (kept for comparison in the tests).
    #[cfg_attr(not(test), allow(dead_code))]
    BackwardEuler(usize),
}

/// [`heat_diffuse`] with a choice of integrator and of restricting the solve to the hits'
/// [`support`] (`restrict`) or not.
fn diffuse_with(
    mesh: &Mesh,
    topology: &Topology,
    restrict: bool,
    face_values: &[f64],
    sigma_abs: f64,
    integrator: Integrator,
) -> Vec<f64> {
    diffuse_with_mass(
        mesh,
        topology,
        restrict,
        face_values,
        sigma_abs,
        integrator,
        KernelMass::Coarse,
    )
}

/// [`diffuse_with`] with a choice of kernel mass.
fn diffuse_with_mass(
    mesh: &Mesh,
    topology: &Topology,
    restrict: bool,
    face_values: &[f64],
    sigma_abs: f64,
    integrator: Integrator,
    mass: KernelMass,
) -> Vec<f64> {
    let nf = mesh.faces.len();
    let value = |f: usize| {
        let v = face_values.get(f).copied().unwrap_or(0.0);
        if v.is_finite() {
            v
        } else {
            0.0
        }
    };
    if !(sigma_abs.is_finite() && sigma_abs > 0.0) {
        // sigma -> 0: the kernel is a delta, S_diff = S_raw.
        return (0..nf).map(value).collect();
    }
    let values: Vec<f64> = (0..nf).map(value).collect();
    if values.iter().all(|&v| v == 0.0) {
        return vec![0.0; nf];
    }
    let region = if restrict {
        support(mesh, &values, SUPPORT_SIGMAS * sigma_abs)
    } else {
        None
    };
    let system = System::assemble(mesh, &topology.face_component, region.as_deref());
    let t = 0.5 * sigma_abs * sigma_abs;
    let positions: Vec<glam::Vec3> = system
        .vertex
        .iter()
        .map(|&v| mesh.positions[v as usize])
        .collect();
    // The resolvent's shift and the polynomial's coefficients (backward Euler: n steps of t / n).
    let (tau, coeffs) = match integrator {
        Integrator::Fitted(m) => {
            let (a, coeffs) = resolvent_polynomial(m);
            (t / a, coeffs)
        }
        Integrator::BackwardEuler(n) => (t / n.max(1) as f64, Vec::new()),
    };
    // The factorisation runs on one thread (see FAER_PAR): the kernel masses are found on the
    // others meanwhile.
    let (z, solver) = rayon::join(
        || match mass {
            KernelMass::Coarse => {
                kernel_mass(mesh, topology, &values, sigma_abs, region.as_deref())
            }
            KernelMass::Fine => {
                kernel_mass_fine(mesh, topology, &values, sigma_abs, region.as_deref())
            }
        },
        || Solver::new(&system, &positions, tau),
    );
    // Each hit's mass is S_raw times its kernel mass Z; onto the face's vertices, 1/3 each.
    // Vertices without area cannot hold a density.
    let mut rhs = vec![0.0; system.mass.len()];
    for ((corners, &v), &zf) in system.corners.iter().zip(&values).zip(&z) {
        if v != 0.0 {
            for &l in corners {
                if let Some(b) = rhs.get_mut(l as usize) {
                    *b += v * zf / 3.0;
                }
            }
        }
    }
    for (b, &m) in rhs.iter_mut().zip(&system.mass) {
        if m <= 0.0 {
            *b = 0.0;
        }
    }
    let density = match integrator {
        Integrator::Fitted(_) => apply_polynomial(&solver, &system.mass, rhs, &coeffs),
        Integrator::BackwardEuler(n) => {
            let mut u = rhs;
            solver.solve(&mut u);
            for _ in 1..n.max(1) {
                u.iter_mut().zip(&system.mass).for_each(|(x, m)| *x *= m);
                solver.solve(&mut u);
            }
            u
        }
    };

    system
        .corners
        .par_iter()
        .map(|corners| {
            let s: f64 = corners
                .iter()
                .map(|&l| density.get(l as usize).copied().unwrap_or(0.0))
                .sum();
            (s / 3.0).max(0.0)
        })
        .collect()
}

/// A multiplicative (Fx-style) hasher for small integer keys: the cell maps hash a million keys
/// per call, where SipHash's DoS resistance buys nothing.
#[derive(Default, Clone, Copy)]
struct FastHash;

struct FastHasher(u64);

impl std::hash::BuildHasher for FastHash {
    type Hasher = FastHasher;
    fn build_hasher(&self) -> FastHasher {
        FastHasher(0)
    }
}

impl std::hash::Hasher for FastHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
}

/// Share of a flat disc's Gaussian mass `2 pi sigma^2` within 3 sigma: `1 - exp(-4.5)`.
const FLAT_SHARE_3_SIGMA: f64 = 0.988_891_003_461_758_4;

/// Side of the cells that hits are grouped by in [`kernel_mass`] (hits of one cell share their
/// Z), in sigma.
const KERNEL_CELL_SIGMAS: f64 = 0.25;

/// Side of the cells whose areas [`kernel_mass`] sums, in sigma.
const KERNEL_SUM_CELL_SIGMAS: f64 = 0.5;

/// Eq. 9's kernel mass around each hit face, `Z = integral of exp(-d^2 / (2 sigma^2)) dA`
/// (0 on faces without hits): `2 pi sigma^2` on a flat open patch, about half that at a
/// boundary, the part's area on a part smaller than the kernel, `w sqrt(2 pi) sigma` on a thin
/// tube of girth `w`. The heat kernel is normalised (its mass is 1 everywhere) while Eq. 9's
/// Gaussian is not, so heat from a hit is scaled by its Z: then both peak at about 1 per hit on
/// any such geometry, where a constant `2 pi sigma^2` would pile heat up on small parts (10 to
/// 30 times Eq. 9 on a model's teeth) and double it at boundaries.
///
/// Faces are lumped into cells of side sigma / 2 per component (area, area-weighted centroid
/// and second moments; cells adjacent when faces across an edge are). Hits are grouped by cells
/// of side sigma / 4 (per component); a group's Z is evaluated at its hits' weighted mean
/// centroid `p` and shared by them. One search per cell serves the groups in it: it reaches the
/// cells connected to it through cells whose centroids lie within 3 sigma of a group (a ball of
/// 3 sigma plus the groups' spread around their centre). A group's Z sums those of the reached
/// cells within 3 sigma of `p` in space, with the straight-line distance for d (close to the
/// geodesic one at that range), each cell by its area at its centroid plus the
/// second-moment term `tr(Q H) / 2` of the Gaussian's Taylor expansion (H its Hessian; the
/// remainder is third order in the cell's extent, at most `0.23 (r / sigma)^3` of the cell's
/// area for faces within r of its centroid). The sum is divided by [`FLAT_SHARE_3_SIGMA`] so
/// that a flat patch gives `2 pi sigma^2`, and capped there: more area than a flat disc within
/// that ball comes from curvature (straight lines are shorter than geodesics) or folds (other
/// sheets, far along the surface), which Eq. 9 would not count. Sheets of one component closer
/// than a cell may share cells; that can only raise Z, up to the cap. With a `region` (the
/// [`support`], which holds every face within 3 sigma of a hit) only its faces are lumped.
///
/// [`kernel_mass_fine`] is the same sum over cells of side sigma / 4 without the second-moment
/// term, one search per group (16 times the work with dense hits); the two agree within 1% of
/// `2 pi sigma^2` (test `heat_kernel_mass_matches_the_fine_sum`).
fn kernel_mass(
    mesh: &Mesh,
    topology: &Topology,
    values: &[f64],
    sigma: f64,
    region: Option<&[bool]>,
) -> Vec<f64> {
    use std::collections::HashMap;
    let nf = mesh.faces.len();
    let flat = std::f64::consts::TAU * sigma * sigma;
    if let Some(z) = flat_kernel_mass(mesh, topology, values, flat) {
        return z;
    }
    let mut z = vec![0.0; nf];
    let inside = |f: usize| region.is_none_or(|r| r.get(f).copied().unwrap_or(false));
    let fine_side = KERNEL_CELL_SIGMAS * sigma;
    let side = KERNEL_SUM_CELL_SIGMAS * sigma;
    let ratio = (KERNEL_SUM_CELL_SIGMAS / KERNEL_CELL_SIGMAS).round() as i64;
    // Per face (in parallel): centroid, area and fine grid cell.
    let per_face: Vec<(DVec3, f64, [i64; 3])> = (0..nf)
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.faces[f].map(|i| {
                mesh.positions
                    .get(i as usize)
                    .map_or(DVec3::ZERO, |p| p.as_dvec3())
            });
            let x = (a + b + c) / 3.0;
            let area = 0.5 * (b - a).cross(c - a).length();
            let q = (x / fine_side).floor();
            (
                x,
                if area.is_finite() { area } else { 0.0 },
                [q.x as i64, q.y as i64, q.z as i64],
            )
        })
        .collect();
    // Summation cells: id per face; area, first and second moments per cell (about the cell's
    // grid corner, so that the central moments keep their precision far from the origin).
    #[derive(Clone, Copy, Default)]
    struct Moments {
        area: f64,
        corner: DVec3,
        first: DVec3,
        // xx, yy, zz, xy, xz, yz
        second: [f64; 6],
    }
    type Key = (u32, i64, i64, i64);
    let mut ids: HashMap<Key, u32, FastHash> = HashMap::default();
    let mut cell_of = vec![u32::MAX; nf];
    let mut moments: Vec<Moments> = Vec::new();
    // Hit groups: (component, fine cell) -> index; its coarse cell, weight and weighted centroid.
    let mut group_ids: HashMap<Key, u32, FastHash> = HashMap::default();
    let mut group_of = vec![u32::MAX; nf];
    let mut groups: Vec<(u32, f64, DVec3)> = Vec::new();
    // Consecutive faces mostly share their cell: remember the last one.
    let mut last: Option<(Key, u32)> = None;
    for f in 0..nf {
        if !inside(f) {
            continue;
        }
        let comp = topology.face_component[f];
        let (x, area, [fx, fy, fz]) = per_face[f];
        let key = (
            comp,
            fx.div_euclid(ratio),
            fy.div_euclid(ratio),
            fz.div_euclid(ratio),
        );
        let id = match last {
            Some((k, id)) if k == key => id,
            _ => {
                let id = *ids.entry(key).or_insert_with(|| {
                    moments.push(Moments {
                        corner: DVec3::new(key.1 as f64, key.2 as f64, key.3 as f64) * side,
                        ..Default::default()
                    });
                    moments.len() as u32 - 1
                });
                last = Some((key, id));
                id
            }
        };
        cell_of[f] = id;
        let m = &mut moments[id as usize];
        let r = x - m.corner;
        m.area += area;
        m.first += r * area;
        for (k, v) in [
            r.x * r.x,
            r.y * r.y,
            r.z * r.z,
            r.x * r.y,
            r.x * r.z,
            r.y * r.z,
        ]
        .into_iter()
        .enumerate()
        {
            m.second[k] += area * v;
        }
        let v = values[f];
        if v != 0.0 {
            let g = *group_ids.entry((comp, fx, fy, fz)).or_insert_with(|| {
                groups.push((id, 0.0, DVec3::ZERO));
                groups.len() as u32 - 1
            });
            group_of[f] = g;
            let e = &mut groups[g as usize];
            e.1 += v.abs();
            e.2 += x * v.abs();
        }
    }
    drop(ids);
    drop(group_ids);
    drop(per_face);
    let nc = moments.len();
    // Per cell: centroid, and the Gaussian's Taylor terms at it.
    let inv_s2 = 1.0 / (sigma * sigma);
    let cells: Vec<Cell> = moments
        .iter()
        .map(|c| {
            if c.area > 0.0 {
                let m = c.first / c.area;
                let s = c.second.map(|v| v / c.area);
                let q = [
                    s[0] - m.x * m.x,
                    s[1] - m.y * m.y,
                    s[2] - m.z * m.z,
                    2.0 * (s[3] - m.x * m.y),
                    2.0 * (s[4] - m.x * m.z),
                    2.0 * (s[5] - m.y * m.z),
                ]
                .map(|v| v * c.area);
                Cell {
                    centre: c.corner + m,
                    area_less_trace: c.area - 0.5 * (q[0] + q[1] + q[2]) * inv_s2,
                    q: q.map(|v| 0.5 * v * inv_s2 * inv_s2),
                }
            } else {
                Cell {
                    centre: c.corner,
                    area_less_trace: 0.0,
                    q: [0.0; 6],
                }
            }
        })
        .collect();
    drop(moments);
    let (offsets, adjacency) = cell_adjacency(topology, &cell_of, nc);
    let centres: Vec<DVec3> = cells.iter().map(|c| c.centre).collect();
    // Groups by cell (CSR), each at its hits' weighted mean centroid.
    let mut by_cell: Vec<(u32, u32)> = groups
        .iter()
        .enumerate()
        .map(|(g, &(c, _, _))| (c, g as u32))
        .collect();
    by_cell.sort_unstable();
    let mut starts: Vec<usize> = Vec::new();
    for (i, w) in by_cell.iter().enumerate() {
        if i == 0 || by_cell[i - 1].0 != w.0 {
            starts.push(i);
        }
    }
    starts.push(by_cell.len());
    let at = |g: u32| {
        let (c, w, m) = groups[g as usize];
        if w > 0.0 {
            m / w
        } else {
            centres[c as usize]
        }
    };
    let reach2 = 9.0 * sigma * sigma;
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    // One search per cell for all its groups: the cells reached from it through cells within
    // 3 sigma of a group (a ball around the groups' centre), then per group the sum over the
    // reached cells within 3 sigma of it.
    let per_cell: Vec<Vec<(u32, f64)>> = starts
        .par_windows(2)
        .map_init(
            || (vec![u32::MAX; nc], Vec::new(), ReachedCells::default()),
            |(stamp, queue, reached), w| {
                let members = &by_cell[w[0]..w[1]];
                let start = members[0].0;
                let ps: Vec<DVec3> = members.iter().map(|&(_, g)| at(g)).collect();
                let centre = ps.iter().copied().sum::<DVec3>() / ps.len() as f64;
                let spread = ps.iter().map(|p| p.distance(centre)).fold(0.0, f64::max);
                let reach = 3.0 * sigma + spread;
                let reach_c2 = reach * reach;
                queue.clear();
                queue.push(start);
                stamp[start as usize] = start;
                let mut head = 0;
                while let Some(&c) = queue.get(head) {
                    head += 1;
                    let r = offsets[c as usize] as usize..offsets[c as usize + 1] as usize;
                    for &g in &adjacency[r] {
                        if stamp[g as usize] != start
                            && centres[g as usize].distance_squared(centre) <= reach_c2
                        {
                            stamp[g as usize] = start;
                            queue.push(g);
                        }
                    }
                }
                reached.fill(queue.iter().map(|&c| &cells[c as usize]), centre);
                members
                    .iter()
                    .zip(&ps)
                    .map(|(&(_, g), &p)| {
                        let sum = crate::lanes::dispatch(
                            #[inline(always)]
                            || reached.sum(p - centre, reach2, inv2s2),
                        );
                        (g, kernel_mass_of_sum(sum, flat))
                    })
                    .collect()
            },
        )
        .collect();
    let mut z_of_group = vec![flat; groups.len()];
    for (g, zg) in per_cell.into_iter().flatten() {
        z_of_group[g as usize] = zg;
    }
    for ((zf, &v), &g) in z.iter_mut().zip(values).zip(&group_of) {
        if v != 0.0 {
            *zf = z_of_group.get(g as usize).copied().unwrap_or(flat);
        }
    }
    z
}

/// A summation cell of [`kernel_mass`]: its centroid and the terms of the Gaussian's Taylor
/// expansion about it, `area - tr(Q) / (2 s^2)` and the second moments `Q` (xx, yy, zz, 2 xy,
/// 2 xz, 2 yz) over `2 s^4`.
struct Cell {
    centre: DVec3,
    area_less_trace: f64,
    q: [f64; 6],
}

/// The cells one search reached, as arrays (offsets from a centre), for [`ReachedCells::sum`].
#[derive(Default)]
struct ReachedCells {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    a: Vec<f64>,
    q: [Vec<f64>; 6],
}

impl ReachedCells {
    fn fill<'a>(&mut self, cells: impl Iterator<Item = &'a Cell>, centre: DVec3) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.a.clear();
        self.q.iter_mut().for_each(Vec::clear);
        for c in cells {
            let u = c.centre - centre;
            self.x.push(u.x);
            self.y.push(u.y);
            self.z.push(u.z);
            self.a.push(c.area_less_trace);
            for (q, &v) in self.q.iter_mut().zip(&c.q) {
                q.push(v);
            }
        }
        let pad = (REACHED_LANES - self.x.len() % REACHED_LANES) % REACHED_LANES;
        for _ in 0..pad {
            self.x.push(1e30);
            self.y.push(0.0);
            self.z.push(0.0);
            self.a.push(0.0);
            self.q.iter_mut().for_each(|q| q.push(0.0));
        }
    }

    /// The kernel mass at offset `p` from the centre: the cells within `sqrt(reach2)` of it,
    /// each by its area and second-moment term.
    #[inline(always)]
    fn sum(&self, p: DVec3, reach2: f64, inv2s2: f64) -> f64 {
        let mut acc = [0.0f64; REACHED_LANES];
        fn lanes(v: &[f64]) -> std::slice::ChunksExact<'_, f64> {
            v.chunks_exact(REACHED_LANES)
        }
        let [q0, q1, q2, q3, q4, q5] = &self.q;
        for (((((x, y), z), a), (q0, q1)), ((q2, q3), (q4, q5))) in lanes(&self.x)
            .zip(lanes(&self.y))
            .zip(lanes(&self.z))
            .zip(lanes(&self.a))
            .zip(lanes(q0).zip(lanes(q1)))
            .zip(lanes(q2).zip(lanes(q3)).zip(lanes(q4).zip(lanes(q5))))
        {
            for k in 0..REACHED_LANES {
                let (ux, uy, uz) = (x[k] - p.x, y[k] - p.y, z[k] - p.z);
                let d2 = ux * ux + uy * uy + uz * uz;
                let quq = q0[k] * ux * ux
                    + q1[k] * uy * uy
                    + q2[k] * uz * uz
                    + q3[k] * ux * uy
                    + q4[k] * ux * uz
                    + q5[k] * uy * uz;
                let g = crate::lanes::exp_neg_f64(-d2 * inv2s2);
                acc[k] += if d2 <= reach2 { (a[k] + quq) * g } else { 0.0 };
            }
        }
        acc.iter().sum()
    }
}

/// Lanes of [`ReachedCells::sum`]; the arrays are padded to a multiple with empty cells far away.
const REACHED_LANES: usize = 8;

/// The adjacency of cells (`cell_of[f]` per face, `u32::MAX` outside) through shared face
/// edges, as CSR: cell `c`'s neighbours are `adjacency[offsets[c]..offsets[c + 1]]`, sorted.
fn cell_adjacency(topology: &Topology, cell_of: &[u32], nc: usize) -> (Vec<u32>, Vec<u32>) {
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for (f, &cf) in cell_of.iter().enumerate() {
        if cf == u32::MAX {
            continue;
        }
        for n in topology.face_neighbors.row(f) {
            if let Some(&cg) = cell_of.get(n.face as usize) {
                if cg != cf && cg != u32::MAX {
                    pairs.push((cf, cg));
                }
            }
        }
    }
    pairs.par_sort_unstable();
    pairs.dedup();
    let mut offsets = vec![0u32; nc + 1];
    for &(a, _) in &pairs {
        offsets[a as usize + 1] += 1;
    }
    for c in 0..nc {
        offsets[c + 1] += offsets[c];
    }
    (offsets, pairs.into_iter().map(|p| p.1).collect())
}

/// Z = `flat` for every hit face, when `topology` does not describe `mesh` and no cells can be
/// formed: what both kernel masses fall back to.
fn flat_kernel_mass(
    mesh: &Mesh,
    topology: &Topology,
    values: &[f64],
    flat: f64,
) -> Option<Vec<f64>> {
    let nf = mesh.faces.len();
    (topology.face_neighbors.rows() != nf || topology.face_component.len() != nf).then(|| {
        values
            .iter()
            .map(|&v| if v != 0.0 { flat } else { 0.0 })
            .collect()
    })
}

/// Z from the kernel's sum over the surface within 3 sigma: rescaled to the whole Gaussian,
/// capped at the flat plane's `flat = 2 pi sigma^2`, and `flat` where the sum is unusable (zero
/// or not finite).
fn kernel_mass_of_sum(sum: f64, flat: f64) -> f64 {
    let z = sum / FLAT_SHARE_3_SIGMA;
    if z.is_finite() && z > 0.0 {
        z.min(flat)
    } else {
        flat
    }
}

/// Side of the cells that [`kernel_mass_fine`] lumps faces into, in sigma.
const KERNEL_FINE_CELL_SIGMAS: f64 = 0.25;

/// The previous [`kernel_mass`]: faces lumped into cells of side sigma / 4 per component (area,
/// area-weighted centroid), the hits of one cell sharing its Z, each cell counted by its area at
/// its centroid. Kept as the reference for [`kernel_mass`] in the tests and for
/// [`heat_diffuse_reference`].
fn kernel_mass_fine(
    mesh: &Mesh,
    topology: &Topology,
    values: &[f64],
    sigma: f64,
    region: Option<&[bool]>,
) -> Vec<f64> {
    use std::collections::HashMap;
    let nf = mesh.faces.len();
    let flat = std::f64::consts::TAU * sigma * sigma;
    if let Some(z) = flat_kernel_mass(mesh, topology, values, flat) {
        return z;
    }
    let mut z = vec![0.0; nf];
    let centroids: Vec<DVec3> = mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect();
    let areas = mesh.face_areas();
    // Cells: id per face, area and area-weighted centroid per cell.
    let side = KERNEL_FINE_CELL_SIGMAS * sigma;
    let mut ids: HashMap<(u32, i64, i64, i64), u32, FastHash> = HashMap::default();
    let mut cell_of = Vec::with_capacity(nf);
    let mut cell_area: Vec<f64> = Vec::new();
    let mut cell_moment: Vec<DVec3> = Vec::new();
    for f in 0..nf {
        if region.is_some_and(|r| !r.get(f).copied().unwrap_or(false)) {
            cell_of.push(u32::MAX);
            continue;
        }
        let q = (centroids[f] / side).floor();
        let key = (
            topology.face_component[f],
            q.x as i64,
            q.y as i64,
            q.z as i64,
        );
        let id = *ids.entry(key).or_insert_with(|| {
            cell_area.push(0.0);
            cell_moment.push(DVec3::ZERO);
            cell_area.len() as u32 - 1
        });
        cell_of.push(id);
        let a = if areas[f].is_finite() { areas[f] } else { 0.0 };
        cell_area[id as usize] += a;
        cell_moment[id as usize] += centroids[f] * a;
    }
    drop(ids);
    let nc = cell_area.len();
    let cell_centre: Vec<DVec3> = (0..nc)
        .map(|c| {
            if cell_area[c] > 0.0 {
                cell_moment[c] / cell_area[c]
            } else {
                DVec3::ZERO
            }
        })
        .collect();
    drop(cell_moment);
    let (offsets, adjacency) = cell_adjacency(topology, &cell_of, nc);
    let adjacent = |c: u32| {
        adjacency[offsets[c as usize] as usize..offsets[c as usize + 1] as usize]
            .iter()
            .copied()
    };
    // Hit groups: the hits of one cell, at their weighted mean centroid.
    let mut groups: HashMap<u32, (f64, DVec3), FastHash> = HashMap::default();
    for (f, &v) in values.iter().enumerate() {
        if v != 0.0 && cell_of[f] != u32::MAX {
            let e = groups.entry(cell_of[f]).or_insert((0.0, DVec3::ZERO));
            e.0 += v.abs();
            e.1 += centroids[f] * v.abs();
        }
    }
    let groups: Vec<(u32, DVec3)> = groups
        .into_iter()
        .map(|(c, (w, m))| {
            (
                c,
                if w > 0.0 {
                    m / w
                } else {
                    cell_centre[c as usize]
                },
            )
        })
        .collect();
    let reach2 = 9.0 * sigma * sigma;
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
    let per_cell: Vec<(u32, f64)> = groups
        .par_iter()
        .map_init(
            || (vec![u32::MAX; nc], Vec::new()),
            |(stamp, queue), &(start, p)| {
                queue.clear();
                stamp[start as usize] = start;
                queue.push(start);
                let mut sum = 0.0;
                let mut head = 0;
                while let Some(&c) = queue.get(head) {
                    head += 1;
                    let d2 = cell_centre[c as usize].distance_squared(p);
                    sum += cell_area[c as usize] * (-d2 * inv2s2).exp();
                    for g in adjacent(c) {
                        if stamp[g as usize] != start
                            && cell_centre[g as usize].distance_squared(p) <= reach2
                        {
                            stamp[g as usize] = start;
                            queue.push(g);
                        }
                    }
                }
                (start, kernel_mass_of_sum(sum, flat))
            },
        )
        .collect();
    let mut z_of_cell = vec![0.0; nc];
    for (c, zc) in per_cell {
        z_of_cell[c as usize] = zc;
    }
    for ((zf, &v), &c) in z.iter_mut().zip(values).zip(&cell_of) {
        if v != 0.0 {
            *zf = z_of_cell.get(c as usize).copied().unwrap_or(flat);
        }
    }
    z
}

/// The faces whose centroid lies within `radius` in space of a hit face's centroid (give or
/// take an eighth of `radius`), or `None` when they are more than [`SUPPORT_MAX_FRACTION`] of the
/// faces. Straight-line distance never exceeds the geodesic one, so this holds the whole
/// geodesic ball of that radius around every hit, with the surface paths inside it. Parts of
/// the surface that are near in space only may be inside too; without a hit on a path to them
/// within the region they stay at exactly 0. Outside the result is 0; at the cut the solve has
/// a natural (no-flux) boundary, which keeps the kernel's far tail inside.
fn support(mesh: &Mesh, values: &[f64], radius: f64) -> Option<Vec<bool>> {
    use std::collections::HashSet;
    let nf = mesh.faces.len();
    let limit = (SUPPORT_MAX_FRACTION * nf as f64) as usize;
    // The support holds every hit face: dense hits rule it out at once.
    if values.iter().filter(|&&v| v != 0.0).count() > limit {
        return None;
    }
    let centroids: Vec<DVec3> = mesh.face_centroids().iter().map(|c| c.as_dvec3()).collect();
    let cell = |p: DVec3, side: f64| {
        let q = (p / side).floor();
        (q.x as i64, q.y as i64, q.z as i64)
    };
    // Cheap bound first: faces within `radius` of a hit lie in the 27 cells of side `radius`
    // around the hit's cell. Too many faces there: give up at once.
    let mut occupied: HashSet<(i64, i64, i64), FastHash> = HashSet::default();
    let fine_side = radius / 8.0;
    let mut fine: HashSet<(i64, i64, i64), FastHash> = HashSet::default();
    for (c, &v) in centroids.iter().zip(values) {
        if v != 0.0 {
            occupied.insert(cell(*c, radius));
            fine.insert(cell(*c, fine_side));
        }
    }
    let mut near: HashSet<(i64, i64, i64), FastHash> = HashSet::default();
    for &(x, y, z) in &occupied {
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    near.insert((x + dx, y + dy, z + dz));
                }
            }
        }
    }
    let candidates = centroids
        .iter()
        .filter(|c| near.contains(&cell(**c, radius)))
        .count();
    if candidates > limit {
        return None;
    }
    // Then the hits, grouped by cells of side radius / 8: a face is inside when its centroid is
    // within `radius` plus half a cell diagonal of an occupied cell's centre.
    let centres: Vec<[f64; 3]> = fine
        .iter()
        .map(|&(x, y, z)| ((DVec3::new(x as f64, y as f64, z as f64) + 0.5) * fine_side).to_array())
        .collect();
    let tree: ImmutableKdTree<f64, 3> = ImmutableKdTree::new_from_slice(&centres);
    let reach = radius + 0.5 * 3f64.sqrt() * fine_side;
    let inside: Vec<bool> = centroids
        .par_iter()
        .map(|c| {
            near.contains(&cell(*c, radius))
                && tree.nearest_one::<SquaredEuclidean>(&c.to_array()).distance <= reach * reach
        })
        .collect();
    (inside.iter().filter(|&&i| i).count() <= limit).then_some(inside)
}

/// Evaluates `p(R) u0 = sum_k c_k P_k(2R - 1) R u0` with `P_k` the Legendre polynomials, by their
/// three-term recurrence (stable: the spectrum of `2R - 1` lies in (-1, 1]). `rhs = M u0`.
/// Uses `coeffs.len()` solves.
fn apply_polynomial(solver: &Solver, mass: &[f64], rhs: Vec<f64>, coeffs: &[f64]) -> Vec<f64> {
    let n = mass.len();
    // R v = A^-1 M v; first term R u0 = A^-1 (M u0) = A^-1 rhs.
    let apply_r = |v: &[f64]| -> Vec<f64> {
        let mut b: Vec<f64> = v.iter().zip(mass).map(|(x, m)| x * m).collect();
        solver.solve(&mut b);
        b
    };
    let mut prev = rhs; // P_0 w0 = w0
    solver.solve(&mut prev);
    let mut acc: Vec<f64> = prev.iter().map(|x| coeffs[0] * x).collect();
    if coeffs.len() == 1 {
        return acc;
    }
    // P_1 w0 = (2R - 1) w0.
    let mut cur: Vec<f64> = apply_r(&prev)
        .iter()
        .zip(&prev)
        .map(|(r, p)| 2.0 * r - p)
        .collect();
    for i in 0..n {
        acc[i] += coeffs[1] * cur[i];
    }
    for (k, &c) in coeffs.iter().enumerate().skip(2) {
        // P_k = ((2k - 1) (2R - 1) P_{k-1} - (k - 1) P_{k-2}) / k
        let km1 = (k - 1) as f64;
        let rc = apply_r(&cur);
        let next: Vec<f64> = (0..n)
            .map(|i| ((2.0 * km1 + 1.0) * (2.0 * rc[i] - cur[i]) - km1 * prev[i]) / k as f64)
            .collect();
        for i in 0..n {
            acc[i] += c * next[i];
        }
        prev = std::mem::replace(&mut cur, next);
    }
    acc
}

/// Lumped mass and cotangent stiffness on the vertices of the faces solved for, renumbered
/// `0..n` in order of first use. A vertex shared by faces of several components (connected
/// through no edge: a bow-tie or a part touching another at a point) gets one copy per
/// component, so that heat, like the face adjacency, never passes there.
struct System {
    /// Local index -> mesh vertex.
    vertex: Vec<u32>,
    /// Local indices of each face's corners (`u32::MAX` for faces not solved for).
    corners: Vec<[u32; 3]>,
    /// Barycentric vertex areas (1/3 of each incident non-degenerate face).
    mass: Vec<f64>,
    /// Off-diagonal stiffness as (lo, hi, w) with lo < hi (local indices), sorted, one entry
    /// per edge: `L[lo][hi] = -w`, `w = (cot alpha + cot beta) / 2`.
    edges: Vec<(u32, u32, f64)>,
    /// `L`'s diagonal: the sum of `w` over each vertex's edges.
    diag: Vec<f64>,
}

impl System {
    /// Over the faces with `region[f]` (all faces without a region); `component[f]` is each
    /// face's connected component (missing entries count as component 0). Faces with an index
    /// out of range are skipped.
    fn assemble(mesh: &Mesh, component: &[u32], region: Option<&[bool]>) -> Self {
        use std::collections::HashMap;
        let nv = mesh.positions.len();
        let used = |f: usize, face: &[u32; 3]| {
            region.is_none_or(|r| r.get(f).copied().unwrap_or(false))
                && face.iter().all(|&i| (i as usize) < nv)
        };
        // (local index, component) of each vertex's first copy; further components' copies.
        let mut first = vec![(u32::MAX, 0u32); nv];
        let mut more: HashMap<(u32, u32), u32> = HashMap::new();
        let mut vertex = Vec::new();
        let mut corners = vec![[u32::MAX; 3]; mesh.faces.len()];
        for (f, face) in mesh.faces.iter().enumerate() {
            if !used(f, face) {
                continue;
            }
            let c = component.get(f).copied().unwrap_or(0);
            for (k, &i) in face.iter().enumerate() {
                let slot = &mut first[i as usize];
                let l = if slot.0 == u32::MAX {
                    *slot = (vertex.len() as u32, c);
                    vertex.push(i);
                    slot.0
                } else if slot.1 == c {
                    slot.0
                } else {
                    *more.entry((i, c)).or_insert_with(|| {
                        vertex.push(i);
                        vertex.len() as u32 - 1
                    })
                };
                corners[f][k] = l;
            }
        }
        drop(first);
        drop(more);
        let n = vertex.len();
        // Per face: area and the weight of each edge (opposite corner i: edge (i+1, i+2)).
        let per_face: Vec<Option<(f64, [f64; 3])>> = mesh
            .faces
            .par_iter()
            .enumerate()
            .map(|(f, face)| {
                if used(f, face) {
                    face_stiffness(mesh, face)
                } else {
                    None
                }
            })
            .collect();
        let mut mass = vec![0.0; n];
        // Edge weights bucketed by their lower vertex (a counting sort), then merged per row.
        let mut start = vec![0u32; n + 1];
        for (&l, fs) in corners.iter().zip(&per_face) {
            let Some((area, _)) = fs else { continue };
            for i in 0..3 {
                mass[l[i] as usize] += area / 3.0;
                let (j, k) = (l[(i + 1) % 3], l[(i + 2) % 3]);
                start[j.min(k) as usize + 1] += 1;
            }
        }
        for v in 0..n {
            start[v + 1] += start[v];
        }
        let mut next = start.clone();
        let mut bucket = vec![(0u32, 0.0f64); start[n] as usize];
        for (&l, fs) in corners.iter().zip(&per_face) {
            let Some((_, w)) = fs else { continue };
            for (i, &wi) in w.iter().enumerate() {
                let (j, k) = (l[(i + 1) % 3], l[(i + 2) % 3]);
                let slot = &mut next[j.min(k) as usize];
                bucket[*slot as usize] = (j.max(k), wi);
                *slot += 1;
            }
        }
        drop(next);
        drop(per_face);
        let mut edges: Vec<(u32, u32, f64)> = Vec::with_capacity(bucket.len() / 2 + 1);
        for lo in 0..n {
            let row = &mut bucket[start[lo] as usize..start[lo + 1] as usize];
            // Ties broken by value, so that sums over an edge's faces are in a fixed order.
            row.sort_unstable_by(|x, y| x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)));
            for &(hi, w) in row.iter() {
                match edges.last_mut() {
                    Some(last) if last.0 == lo as u32 && last.1 == hi => last.2 += w,
                    _ => edges.push((lo as u32, hi, w)),
                }
            }
        }
        let mut diag = vec![0.0; n];
        for &(lo, hi, w) in &edges {
            diag[lo as usize] += w;
            diag[hi as usize] += w;
        }
        System {
            vertex,
            corners,
            mass,
            edges,
            diag,
        }
    }
}

/// Area and half-cotangent edge weights of one face, `None` when degenerate.
fn face_stiffness(mesh: &Mesh, face: &[u32; 3]) -> Option<(f64, [f64; 3])> {
    let [a, b, c] = *face;
    if a == b || b == c || a == c {
        return None;
    }
    let p = face.map(|i| mesh.positions.get(i as usize).map(|v| v.as_dvec3()));
    let [Some(pa), Some(pb), Some(pc)] = p else {
        return None;
    };
    let corners = [pa, pb, pc];
    let double_area = (pb - pa).cross(pc - pa).length();
    let longest = (0..3)
        .map(|i| (corners[(i + 1) % 3] - corners[i]).length_squared())
        .fold(0.0, f64::max);
    if !(double_area.is_finite() && double_area > DEGENERATE_RATIO * longest) {
        return None;
    }
    let cot = |i: usize| -> f64 {
        let o: DVec3 = corners[i];
        (corners[(i + 1) % 3] - o).dot(corners[(i + 2) % 3] - o) / double_area
    };
    let cots = [cot(0), cot(1), cot(2)];
    let largest = cots.iter().fold(0.0f64, |m, c| m.max(c.abs()));
    let shrink = if largest > COT_CAP {
        COT_CAP / largest
    } else {
        1.0
    };
    Some((0.5 * double_area, cots.map(|c| 0.5 * c * shrink)))
}

/// Solves `(M + tau L) x = b`: one sparse Cholesky factorisation, with a preconditioned
/// conjugate-gradient fallback should the factorisation fail (out of memory, or a matrix that
/// rounding made indefinite).
enum Solver {
    Cholesky(Box<Cholesky>),
    Cg(LowerCsc),
}

/// A numeric sparse `L L^T` factor and its symbolic structure.
struct Cholesky {
    symbolic: SymbolicCholesky<u32>,
    values: Vec<f64>,
}

/// The lower triangle (diagonal first in each column) of a symmetric matrix in CSC form.
struct LowerCsc {
    col_ptr: Vec<u32>,
    row_idx: Vec<u32>,
    val: Vec<f64>,
}

impl Solver {
    fn new(system: &System, positions: &[glam::Vec3], tau: f64) -> Self {
        let matrix = LowerCsc::of(system, tau);
        match matrix.cholesky(Some(nested_dissection(system, positions))) {
            Some(llt) => Solver::Cholesky(Box::new(llt)),
            None => Solver::Cg(matrix),
        }
    }

    fn solve(&self, b: &mut [f64]) {
        match self {
            Solver::Cholesky(c) => {
                let n = b.len();
                let par = FAER_PAR;
                let mut mem = MemBuffer::new(c.symbolic.solve_in_place_scratch::<f64>(1, par));
                LltRef::new(&c.symbolic, &c.values).solve_in_place_with_conj(
                    Conj::No,
                    MatMut::from_column_major_slice_mut(b, n, 1),
                    par,
                    MemStack::new(&mut mem),
                );
            }
            Solver::Cg(m) => m.cg_solve(b),
        }
    }
}

/// A fill-reducing elimination order for the vertex graph: geometric nested dissection. The
/// vertex set is split at the median of its longest bounding-box axis; the vertices of one half
/// (the one where they are fewer) with a neighbour in the other form the separator, which is
/// eliminated after both halves, recursively. On a surface a plane cuts a curve, O(sqrt n)
/// vertices, which keeps the factor's fill near O(n log n). On igea_loop1 (537 k vertices) it
/// gives 44 M factor entries against 53 M for faer's AMD, and a factorisation about 1.5 times
/// faster (supernodes follow the separators). Returns the order (position -> vertex).
fn nested_dissection(system: &System, positions: &[glam::Vec3]) -> Vec<u32> {
    use std::sync::atomic::{AtomicU32, Ordering};
    let nv = system.mass.len();
    // Symmetric adjacency (CSR) from the edge list.
    let mut offsets = vec![0u32; nv + 1];
    for &(lo, hi, _) in &system.edges {
        offsets[lo as usize + 1] += 1;
        offsets[hi as usize + 1] += 1;
    }
    for i in 0..nv {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    let mut adj = vec![0u32; offsets[nv] as usize];
    for &(lo, hi, _) in &system.edges {
        adj[fill[lo as usize] as usize] = hi;
        fill[lo as usize] += 1;
        adj[fill[hi as usize] as usize] = lo;
        fill[hi as usize] += 1;
    }
    drop(fill);

    /// Shared state of the recursion. `tag[v]` is `2 id + half` for the split `id` that last
    /// placed v (half 0 lower, 1 upper): a neighbour counts as across only when it carries the
    /// current split's id, so that splits of disjoint ranges can run at the same time and the
    /// result is the same as one after the other.
    struct Dissection<'a> {
        positions: &'a [glam::Vec3],
        offsets: &'a [u32],
        adj: &'a [u32],
        tag: Vec<AtomicU32>,
        next_id: AtomicU32,
    }
    impl Dissection<'_> {
        fn pos(&self, v: u32) -> glam::Vec3 {
            self.positions.get(v as usize).copied().unwrap_or_default()
        }
        fn across(&self, v: u32, id: u32) -> bool {
            let own = self.tag[v as usize].load(Ordering::Relaxed);
            let r = self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize;
            self.adj[r].iter().any(|&w| {
                let t = self.tag[w as usize].load(Ordering::Relaxed);
                t >> 1 == id && t != own
            })
        }
        /// Orders `verts` into `out` (same length): the first half's interior, the second
        /// half, then the separator, recursively.
        fn split(&self, verts: &mut [u32], out: &mut [u32]) {
            const LEAF: usize = 8;
            /// Below this many vertices the halves are ordered one after the other.
            const PARALLEL_MIN: usize = 16_384;
            if verts.len() <= LEAF {
                out.copy_from_slice(verts);
                return;
            }
            let (mut lo, mut hi) = (
                glam::Vec3::splat(f32::INFINITY),
                glam::Vec3::splat(f32::NEG_INFINITY),
            );
            for &v in verts.iter() {
                lo = lo.min(self.pos(v));
                hi = hi.max(self.pos(v));
            }
            let ext = hi - lo;
            let axis = if ext.x >= ext.y && ext.x >= ext.z {
                0
            } else if ext.y >= ext.z {
                1
            } else {
                2
            };
            let mid = verts.len() / 2;
            verts.select_nth_unstable_by(mid, |&u, &v| {
                self.pos(u)[axis].total_cmp(&self.pos(v)[axis])
            });
            let id = self.next_id.fetch_add(1, Ordering::Relaxed);
            for (i, &v) in verts.iter().enumerate() {
                let half = u32::from(i >= mid);
                self.tag[v as usize].store(2 * id + half, Ordering::Relaxed);
            }
            // The separator is the boundary (vertices with a neighbour across) of the half
            // where it is smaller; that half's interior, the other half, then the separator.
            let lower_sep = verts[..mid].iter().filter(|&&v| self.across(v, id)).count();
            let upper_sep = verts[mid..].iter().filter(|&&v| self.across(v, id)).count();
            let first_len = if upper_sep < lower_sep {
                // Put the upper half first so that the separator half is always the first.
                verts.rotate_left(mid);
                verts.len() - mid
            } else {
                mid
            };
            let (first, second) = verts.split_at_mut(first_len);
            let mut k = 0;
            for i in 0..first.len() {
                if !self.across(first[i], id) {
                    first.swap(i, k);
                    k += 1;
                }
            }
            let (interior, separator) = first.split_at_mut(k);
            let (out_interior, rest) = out.split_at_mut(k);
            let (out_second, out_separator) = rest.split_at_mut(second.len());
            out_separator.copy_from_slice(separator);
            if interior.len().min(second.len()) >= PARALLEL_MIN {
                rayon::join(
                    || self.split(interior, out_interior),
                    || self.split(second, out_second),
                );
            } else {
                self.split(interior, out_interior);
                self.split(second, out_second);
            }
        }
    }
    let state = Dissection {
        positions,
        offsets: &offsets,
        adj: &adj,
        tag: (0..nv).map(|_| AtomicU32::new(u32::MAX)).collect(),
        next_id: AtomicU32::new(0),
    };
    let mut verts: Vec<u32> = (0..nv as u32).collect();
    let mut order = vec![0u32; nv];
    state.split(&mut verts, &mut order);
    order
}

impl LowerCsc {
    /// `M + tau L`; a vertex without area (isolated, or only on degenerate faces) has no
    /// stiffness either and gets a unit diagonal, so the matrix stays SPD.
    fn of(system: &System, tau: f64) -> Self {
        let nv = system.mass.len();
        let mut col_ptr = vec![0u32; nv + 1];
        for &(lo, _, _) in &system.edges {
            col_ptr[lo as usize + 1] += 1;
        }
        for j in 0..nv {
            col_ptr[j + 1] += col_ptr[j] + 1; // + the diagonal
        }
        let nnz = system.edges.len() + nv;
        let mut row_idx = Vec::with_capacity(nnz);
        let mut val = Vec::with_capacity(nnz);
        let mut e = 0;
        for j in 0..nv {
            let m = system.mass[j];
            row_idx.push(j as u32);
            val.push(if m > 0.0 {
                m + tau * system.diag[j]
            } else {
                1.0
            });
            while let Some(&(lo, hi, w)) = system.edges.get(e) {
                if lo as usize != j {
                    break;
                }
                row_idx.push(hi);
                val.push(-tau * w);
                e += 1;
            }
        }
        LowerCsc {
            col_ptr,
            row_idx,
            val,
        }
    }

    fn n(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// Factorises with the given elimination order (position -> vertex), or AMD without one.
    fn cholesky(&self, order: Option<Vec<u32>>) -> Option<Cholesky> {
        let n = self.n();
        let symbolic =
            SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
        let matrix = SparseColMatRef::new(symbolic, &self.val);
        // The inverse of a valid order; anything else falls back to AMD.
        let inverse = order.as_ref().and_then(|fwd| {
            let mut inv = vec![u32::MAX; n];
            for (i, &v) in fwd.iter().enumerate() {
                let slot = inv.get_mut(v as usize)?;
                if *slot != u32::MAX {
                    return None;
                }
                *slot = i as u32;
            }
            (fwd.len() == n).then_some(inv)
        });
        let ordering = match (&order, &inverse) {
            (Some(fwd), Some(inv)) => SymmetricOrdering::Custom(PermRef::new_checked(fwd, inv, n)),
            _ => SymmetricOrdering::Amd,
        };
        let sym = factorize_symbolic_cholesky(symbolic, Side::Lower, ordering, Default::default())
            .ok()?;
        let mut values = Vec::new();
        values.try_reserve_exact(sym.len_val()).ok()?;
        values.resize(sym.len_val(), 0.0f64);
        let par = FAER_PAR;
        let mut mem =
            MemBuffer::try_new(sym.factorize_numeric_llt_scratch::<f64>(par, Default::default()))
                .ok()?;
        sym.factorize_numeric_llt(
            &mut values,
            matrix,
            Side::Lower,
            Default::default(),
            par,
            MemStack::new(&mut mem),
            Default::default(),
        )
        .ok()?;
        Some(Cholesky {
            symbolic: sym,
            values,
        })
    }

    /// `y = A x` from the lower triangle.
    fn mul(&self, x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.n() {
            let range = self.col_ptr[j] as usize..self.col_ptr[j + 1] as usize;
            for (&i, &a) in self.row_idx[range.clone()].iter().zip(&self.val[range]) {
                let i = i as usize;
                y[i] += a * x[j];
                if i != j {
                    y[j] += a * x[i];
                }
            }
        }
    }

    /// Jacobi-preconditioned conjugate gradients, in place, to a relative residual of 1e-12 or
    /// [`CG_MAX_ITERATIONS`] (`M + tau L` with tau ~ sigma^2 is well conditioned: a few hundred
    /// iterations).
    fn cg_solve(&self, b: &mut [f64]) {
        let n = self.n();
        let inv_diag: Vec<f64> = (0..n)
            .map(|j| 1.0 / self.val[self.col_ptr[j] as usize])
            .collect();
        let norm_b = b.iter().map(|v| v * v).sum::<f64>().sqrt();
        if norm_b == 0.0 {
            return;
        }
        let mut x = vec![0.0; n];
        let mut r = b.to_vec();
        let mut z: Vec<f64> = r.iter().zip(&inv_diag).map(|(r, d)| r * d).collect();
        let mut p = z.clone();
        let mut ap = vec![0.0; n];
        let mut rz: f64 = r.iter().zip(&z).map(|(r, z)| r * z).sum();
        for _ in 0..CG_MAX_ITERATIONS {
            self.mul(&p, &mut ap);
            let pap: f64 = p.iter().zip(&ap).map(|(p, a)| p * a).sum();
            if pap.is_nan() || pap <= 0.0 {
                break;
            }
            let alpha = rz / pap;
            for i in 0..n {
                x[i] += alpha * p[i];
                r[i] -= alpha * ap[i];
            }
            if r.iter().map(|v| v * v).sum::<f64>().sqrt() <= 1e-12 * norm_b {
                break;
            }
            for i in 0..n {
                z[i] = r[i] * inv_diag[i];
            }
            let rz_new: f64 = r.iter().zip(&z).map(|(r, z)| r * z).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                p[i] = z[i] + beta * p[i];
            }
        }
        b.copy_from_slice(&x);
    }
}

/// The shift `a` (tau = t / a) and Legendre coefficients `c_0..c_{m-1}` of
/// `p(r) = r sum_k c_k P_k(2r - 1)` approximating `exp(-t lambda)` at `r = 1 / (1 + tau lambda)`,
/// i.e. `f(r) = exp(-a (1/r - 1))` on (0, 1].
///
/// Fit: least squares in `d lambda` (so in the flat-plane kernel's L2 norm, by Plancherel),
/// which for `q = p / r` is the plain L2 norm on [0, 1] where the Legendre basis is orthogonal,
/// under two constraints: `q(1) = 1` (mass is conserved) and, for m >= 2, `q(0) = 0` (no
/// logarithmic spike at the source: `p(r) ~ r` at large lambda is the backward-Euler
/// Bessel-K0 singularity). `a` is scanned for the smallest residual. m = 1 is plain backward
/// Euler (a = 1, q = 1).
fn resolvent_polynomial(m: usize) -> (f64, Vec<f64>) {
    if m <= 1 {
        return (1.0, vec![1.0]);
    }
    let (x, w) = gauss_legendre_01(200.max(4 * m));
    // Legendre values at the nodes, row per node.
    let legendre: Vec<Vec<f64>> = x
        .iter()
        .map(|&r| legendre_values(m, 2.0 * r - 1.0))
        .collect();
    let fit = |a: f64| -> (f64, Vec<f64>) {
        let g = |r: f64| (-a * (1.0 / r - 1.0)).exp() / r;
        let gs: Vec<f64> = x.iter().map(|&r| g(r)).collect();
        // Unconstrained: b_k = (2k+1) <g, P_k>.
        let mut b = vec![0.0; m];
        for ((pk, gi), wi) in legendre.iter().zip(&gs).zip(&w) {
            for k in 0..m {
                b[k] += (2 * k + 1) as f64 * wi * gi * pk[k];
            }
        }
        // min sum (c_k - b_k)^2 / (2k+1) s.t. sum c_k = 1 (q(1)), sum (-1)^k c_k = 0 (q(0)):
        // c = b + D S^T mu, D = diag(2k+1), S the two constraint rows.
        let d: Vec<f64> = (0..m).map(|k| (2 * k + 1) as f64).collect();
        let s: Vec<f64> = (0..m)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let a11: f64 = d.iter().sum();
        let a12: f64 = d.iter().zip(&s).map(|(d, s)| d * s).sum();
        let r1 = 1.0 - b.iter().sum::<f64>();
        let r2 = -b.iter().zip(&s).map(|(b, s)| b * s).sum::<f64>();
        let det = a11 * a11 - a12 * a12;
        let mu1 = (r1 * a11 - r2 * a12) / det;
        let mu2 = (a11 * r2 - a12 * r1) / det;
        let c: Vec<f64> = (0..m).map(|k| b[k] + d[k] * (mu1 + mu2 * s[k])).collect();
        let err: f64 = legendre
            .iter()
            .zip(&gs)
            .zip(&w)
            .map(|((pk, gi), wi)| {
                let q: f64 = pk.iter().zip(&c).map(|(p, c)| p * c).sum();
                wi * (q - gi) * (q - gi)
            })
            .sum();
        (err, c)
    };
    // Coarse scan of a, then golden-section refinement around the best.
    let step = 0.25;
    let mut best = (f64::INFINITY, 1.0);
    for i in 1..=(8 * m).max(16) {
        let a = i as f64 * step;
        let e = fit(a).0;
        if e < best.0 {
            best = (e, a);
        }
    }
    let (mut lo, mut hi) = ((best.1 - step).max(1e-3), best.1 + step);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..40 {
        let (m1, m2) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
        if fit(m1).0 < fit(m2).0 {
            hi = m2;
        } else {
            lo = m1;
        }
    }
    let a = 0.5 * (lo + hi);
    (a, fit(a).1)
}

/// `P_0(y) .. P_{m-1}(y)`.
fn legendre_values(m: usize, y: f64) -> Vec<f64> {
    let mut p = Vec::with_capacity(m.max(2));
    p.push(1.0);
    p.push(y);
    for k in 1..m.saturating_sub(1) {
        let next = ((2 * k + 1) as f64 * y * p[k] - k as f64 * p[k - 1]) / (k + 1) as f64;
        p.push(next);
    }
    p.truncate(m);
    p
}

/// Gauss-Legendre nodes and weights on [0, 1].
fn gauss_legendre_01(n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut x = Vec::with_capacity(n);
    let mut w = Vec::with_capacity(n);
    let eval = |z: f64| {
        let (mut p0, mut p1) = (1.0, z);
        for k in 2..=n {
            let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
            p0 = p1;
            p1 = p2;
        }
        let dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
        (p1, dp)
    };
    for i in 0..n {
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..100 {
            let (p, dp) = eval(z);
            let dz = p / dp;
            z -= dz;
            if dz.abs() < 1e-15 {
                break;
            }
        }
        let (_, dp) = eval(z);
        x.push(0.5 * (1.0 - z));
        w.push(1.0 / ((1.0 - z * z) * dp * dp));
    }
    (x, w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use meshgaze_mesh::procedural::{demo_scene, grid_plane, icosphere, parallel_plates, u_strip};
    use std::path::Path;
    use std::time::Instant;

    fn pearson(a: &[f64], b: &[f64]) -> f64 {
        meshgaze_metrics::cc(a, b).unwrap_or(f64::NAN)
    }

    /// Small deterministic generator (SplitMix64) for hit positions.
    struct Rng(u64);
    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^ (z >> 31)
        }
        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }
    }

    fn nearest_face(mesh: &Mesh, p: Vec3) -> usize {
        let c = mesh.face_centroids();
        (0..c.len())
            .min_by(|&a, &b| c[a].distance(p).total_cmp(&c[b].distance(p)))
            .unwrap_or(0)
    }

    /// One hit at the centre of a flat square: heat map vs the analytic Gaussian of the centroid
    /// distance, within 4 sigma. Returns (CC, max |error| / 1, peak at the hit face).
    fn flat_single_hit(integrator: Integrator) -> (f64, f64, f64) {
        let mesh = grid_plane(1.0, 200);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let hit = nearest_face(&mesh, Vec3::ZERO);
        let mut raw = vec![0.0; mesh.faces.len()];
        raw[hit] = 1.0;
        let out = diffuse_with(
            &mesh,
            &Topology::build(&mesh),
            false,
            &raw,
            sigma,
            integrator,
        );
        let centroids = mesh.face_centroids();
        let (mut h, mut g) = (Vec::new(), Vec::new());
        for (f, c) in centroids.iter().enumerate() {
            let d = c.distance(centroids[hit]) as f64;
            if d < 4.0 * sigma {
                h.push(out[f]);
                g.push((-d * d / (2.0 * sigma * sigma)).exp());
            }
        }
        let max_err = h
            .iter()
            .zip(&g)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        (pearson(&h, &g), max_err, out[hit])
    }

    #[test]
    fn heat_flat_single_hit_matches_the_gaussian_and_its_scale() {
        let mesh = grid_plane(1.0, 200);
        let topo = Topology::build(&mesh);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let hit = nearest_face(&mesh, Vec3::ZERO);
        let mut raw = vec![0.0; mesh.faces.len()];
        raw[hit] = 1.0;
        let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
        let (cc, max_err, peak) = flat_single_hit(Integrator::Fitted(4));
        println!("flat: CC {cc:.5}, peak {peak:.4}, max error {max_err:.4}");
        assert!(cc > 0.99, "CC {cc}");
        assert!((peak - 1.0).abs() < 0.15, "peak {peak}");
        assert!(max_err < 0.15, "max error {max_err}");
        // The support-restricted solve (heat_diffuse) agrees with the whole-mesh one.
        assert!(
            (out[hit] - peak).abs() < 1e-5 * peak,
            "{} vs {peak}",
            out[hit]
        );
        // Mass: sum S_diff * area = 2 pi sigma^2 per hit (the border is 17 sigma away).
        let areas = mesh.face_areas();
        let total: f64 = out.iter().zip(&areas).map(|(v, a)| v * a).sum();
        let expected = std::f64::consts::TAU * sigma * sigma;
        assert!(
            (total / expected - 1.0).abs() < 0.01,
            "{total} vs {expected}"
        );
    }

    /// The kernel mass from cells of side sigma / 2 with second moments against the sum over
    /// cells of side sigma / 4 (the previous method): within 1% of `2 pi sigma^2` on a plane
    /// (interior and boundary), a sphere, a thin tube, the demo scene and the real meshes of
    /// `../shared/meshes` when present, with dense hits.
    #[test]
    fn heat_kernel_mass_matches_the_fine_sum() {
        let check = |name: &str, mesh: &Mesh, sigma: f64, every: usize| {
            let topo = Topology::build(mesh);
            let nf = mesh.faces.len();
            let raw: Vec<f64> = (0..nf)
                .map(|f| {
                    if f % every == 0 {
                        1.0 + (f % 3) as f64
                    } else {
                        0.0
                    }
                })
                .collect();
            let coarse = kernel_mass(mesh, &topo, &raw, sigma, None);
            let fine = kernel_mass_fine(mesh, &topo, &raw, sigma, None);
            let flat = std::f64::consts::TAU * sigma * sigma;
            let (mut worst, mut sum, mut n) = (0.0f64, 0.0, 0);
            for f in 0..nf {
                if raw[f] != 0.0 {
                    let e = (coarse[f] - fine[f]).abs() / flat;
                    worst = worst.max(e);
                    sum += e;
                    n += 1;
                } else {
                    assert_eq!(coarse[f], 0.0);
                }
            }
            println!(
                "{name}: {n} hit faces, Z difference mean {:.2e}, max {worst:.2e} of 2 pi sigma^2",
                sum / n.max(1) as f64
            );
            assert!(worst < 0.01, "{name}: {worst}");
        };
        let plane = grid_plane(1.0, 200);
        check("plane", &plane, 0.02 * plane.aabb_diagonal() as f64, 1);
        let sphere = icosphere(1.0, 5);
        check("sphere", &sphere, 0.02 * sphere.aabb_diagonal() as f64, 1);
        let tube = meshgaze_mesh::procedural::cylinder(0.0025, 0.5, 16, 500);
        check("thin tube", &tube, 0.02, 1);
        let scene = demo_scene();
        check("demo scene", &scene, 0.02 * scene.aabb_diagonal() as f64, 2);
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes");
        for name in [
            "lt100k/spot/spot.obj",
            "lt100k/armadillo_29k.ply",
            "200k_300k/igea.ply",
        ] {
            let path = root.join(name);
            let Ok(prepared) = meshgaze_mesh::PreparedMesh::open(&path, &Default::default()) else {
                println!("skipping {name}");
                continue;
            };
            let mesh = &prepared.mesh;
            check(name, mesh, 0.02 * mesh.aabb_diagonal() as f64, 1);
        }
    }

    /// Fitted resolvent polynomial vs backward Euler with the same number of solves: the table
    /// behind the default `heat_steps`; fails if the fit is not better than backward Euler.
    /// Eq. 9 at its own face is 1 per hit wherever the hit is; the normalised heat kernel alone
    /// would give about 2 at a boundary, 8 on a sphere of radius sigma / 4 and 3 on a tube of
    /// radius sigma / 8. The kernel mass Z keeps the scale.
    #[test]
    fn heat_keeps_eq9s_scale_at_boundaries_small_parts_and_thin_tubes() {
        let single = |mesh: &Mesh, hit: usize, sigma: f64| {
            let topo = Topology::build(mesh);
            let mut raw = vec![0.0; mesh.faces.len()];
            raw[hit] = 1.0;
            heat_diffuse(mesh, &topo, &raw, sigma, 4)
        };
        // Boundary: a hit on the edge of a square.
        let mesh = grid_plane(1.0, 200);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let hit = nearest_face(&mesh, Vec3::new(0.0, -0.5, 0.0));
        let out = single(&mesh, hit, sigma);
        let c = mesh.face_centroids();
        let (mut h, mut g) = (Vec::new(), Vec::new());
        for (f, x) in c.iter().enumerate() {
            let d = x.distance(c[hit]) as f64;
            if d < 4.0 * sigma {
                h.push(out[f]);
                g.push((-d * d / (2.0 * sigma * sigma)).exp());
            }
        }
        let cc = pearson(&h, &g);
        println!("boundary: peak {:.4}, CC {cc:.5}", out[hit]);
        assert!(
            (out[hit] - 1.0).abs() < 0.15 && cc > 0.99,
            "boundary: peak {}, CC {cc}",
            out[hit]
        );

        // A part smaller than the kernel: a sphere of radius sigma / 4.
        let sigma = 0.02;
        let mesh = icosphere(0.25 * sigma as f32, 3);
        let hit = 0;
        let out = single(&mesh, hit, sigma);
        let c = mesh.face_centroids();
        let dir = c[hit].normalize().as_dvec3();
        let worst = c
            .iter()
            .zip(&out)
            .map(|(x, v)| {
                let gd = 0.25 * sigma * x.normalize().as_dvec3().dot(dir).clamp(-1.0, 1.0).acos();
                (v / (-gd * gd / (2.0 * sigma * sigma)).exp() - 1.0).abs()
            })
            .fold(0.0, f64::max);
        println!(
            "small sphere: peak {:.4}, worst ratio error {worst:.3}",
            out[hit]
        );
        // Heat evens out over so small a part (Eq. 9 falls to 0.73 at the far side): the scale
        // holds, the shape only roughly.
        assert!(
            (out[hit] - 1.0).abs() < 0.15,
            "small sphere: peak {}",
            out[hit]
        );
        assert!(worst < 0.35, "small sphere: {worst}");

        // A thin tube: radius sigma / 8; Eq. 9 is a Gaussian of the distance along it.
        let mesh = meshgaze_mesh::procedural::cylinder(0.125 * sigma as f32, 0.5, 16, 500);
        let hit = nearest_face(&mesh, Vec3::new(0.0025, 0.0, 0.25));
        let out = single(&mesh, hit, sigma);
        let c = mesh.face_centroids();
        let (mut h, mut g) = (Vec::new(), Vec::new());
        for (f, x) in c.iter().enumerate() {
            let d = (x.z - c[hit].z).abs() as f64;
            if d < 4.0 * sigma {
                h.push(out[f]);
                g.push((-d * d / (2.0 * sigma * sigma)).exp());
            }
        }
        let cc = pearson(&h, &g);
        println!("thin tube: peak {:.4}, CC {cc:.5}", out[hit]);
        assert!(
            (out[hit] - 1.0).abs() < 0.2 && cc > 0.98,
            "tube: peak {}, CC {cc}",
            out[hit]
        );
    }

    #[test]
    fn heat_fitted_polynomial_beats_backward_euler() {
        println!("solves | fitted: CC, max err, peak | backward Euler: CC, max err, peak");
        for n in [1usize, 2, 3, 4, 6, 8] {
            let f = flat_single_hit(Integrator::Fitted(n));
            let b = flat_single_hit(Integrator::BackwardEuler(n));
            println!(
                "{n:6} | {:.5} {:.4} {:.4} | {:.5} {:.4} {:.4}",
                f.0, f.1, f.2, b.0, b.1, b.2
            );
            if n >= 3 {
                assert!(
                    f.1 < 0.5 * b.1,
                    "n = {n}: fitted {f:?}, backward Euler {b:?}"
                );
            }
        }
    }

    #[test]
    fn heat_resolvent_polynomial_conserves_mass_and_has_no_source_spike() {
        for m in 2..=12 {
            let (a, c) = resolvent_polynomial(m);
            assert!(a > 0.0 && a.is_finite());
            let q1: f64 = c.iter().sum();
            let q0: f64 = c
                .iter()
                .enumerate()
                .map(|(k, c)| if k % 2 == 0 { *c } else { -c })
                .sum();
            assert!((q1 - 1.0).abs() < 1e-12 && q0.abs() < 1e-12, "m {m}: {c:?}");
        }
    }

    #[test]
    fn heat_never_crosses_the_gap_between_parallel_plates() {
        let mesh = parallel_plates(1.0, 60, 0.01);
        let topo = Topology::build(&mesh);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let half = mesh.faces.len() / 2;
        let mut rng = Rng(7);
        let mut raw = vec![0.0; mesh.faces.len()];
        let centroids = mesh.face_centroids();
        for _ in 0..200 {
            let f = rng.below(half);
            raw[f] += 1.0;
        }
        // Hits also right above the middle of the lower plate.
        raw[nearest_face(&mesh, Vec3::ZERO)] += 5.0;
        let areas = mesh.face_areas();
        // Both the whole-mesh solve and the support-restricted one.
        for restrict in [false, true] {
            let out = diffuse_with(&mesh, &topo, restrict, &raw, sigma, Integrator::Fitted(4));
            let mass = |r: std::ops::Range<usize>| r.map(|f| out[f] * areas[f]).sum::<f64>();
            let (upper, lower) = (mass(0..half), mass(half..out.len()));
            assert!(upper > 0.0);
            assert!(lower < 1e-6 * upper, "lower plate got {lower} of {upper}");
        }
        assert!(centroids[..half].iter().all(|c| c.z == 0.0));
    }

    #[test]
    fn heat_stays_on_its_arm_of_a_u_strip() {
        // Arms 0.02 apart (about one sigma), 2 apart along the surface.
        let mesh = u_strip(1.0, 0.3, 0.02, 100);
        let topo = Topology::build(&mesh);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let centroids = mesh.face_centroids();
        // Hits near the free end of the upper arm (x ~ 0.9, z > 0).
        let src = nearest_face(&mesh, Vec3::new(0.9, 0.0, 0.01));
        let facing = nearest_face(&mesh, Vec3::new(0.9, 0.0, -0.01));
        assert!(centroids[src].z > 0.0 && centroids[facing].z < 0.0);
        assert!(centroids[src].distance(centroids[facing]) < 0.03);
        let mut raw = vec![0.0; mesh.faces.len()];
        raw[src] = 10.0;
        for n in topo.face_neighbors.row(src) {
            raw[n.face as usize] += 3.0;
        }
        for restrict in [false, true] {
            let out = diffuse_with(&mesh, &topo, restrict, &raw, sigma, Integrator::Fitted(4));
            let peak = out.iter().copied().fold(0.0, f64::max);
            assert!(peak > 1.0);
            // The whole lower arm beyond the bend region stays dark.
            let lower_max = centroids
                .iter()
                .zip(&out)
                .filter(|(c, _)| c.z < 0.0 && c.x > 0.5)
                .map(|(_, v)| *v)
                .fold(0.0, f64::max);
            let facing = out[facing];
            assert!(facing < 1e-6 * peak, "facing face {facing} of {peak}");
            assert!(lower_max < 1e-6 * peak, "lower arm {lower_max} of {peak}");
        }
    }

    #[test]
    fn heat_restricted_to_the_support_matches_the_whole_mesh_solve() {
        let mesh = icosphere(1.0, 6);
        let topo = Topology::build(&mesh);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let centroids = mesh.face_centroids();
        // A cluster of hits around one point, as from a few fixations.
        let mut rng = Rng(9);
        let mut raw = vec![0.0; mesh.faces.len()];
        let centre = Vec3::new(0.6, -0.3, 0.74).normalize();
        let near: Vec<usize> = (0..mesh.faces.len())
            .filter(|&f| centroids[f].distance(centre) < 0.15)
            .collect();
        for _ in 0..500 {
            raw[near[rng.below(near.len())]] += 1.0;
        }
        let Some(region) = support(&mesh, &raw, SUPPORT_SIGMAS * sigma) else {
            panic!("the support of a cluster should be small");
        };
        let inside = region.iter().filter(|&&r| r).count();
        assert!(inside < mesh.faces.len() / 4, "{inside} faces");
        let whole = diffuse_with(&mesh, &topo, false, &raw, sigma, Integrator::Fitted(4));
        let restricted = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
        let peak = whole.iter().copied().fold(0.0, f64::max);
        let err = whole
            .iter()
            .zip(&restricted)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        println!(
            "support: {inside} of {} faces, max difference {:.2e} of the peak",
            mesh.faces.len(),
            err / peak
        );
        assert!(err < 1e-5 * peak, "max difference {err} vs peak {peak}");
    }

    #[test]
    fn heat_on_a_sphere_follows_the_great_circle_gaussian() {
        let mesh = icosphere(1.0, 5);
        let topo = Topology::build(&mesh);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let centroids = mesh.face_centroids();
        let hit = nearest_face(&mesh, Vec3::new(0.3, 0.5, 0.8).normalize());
        let mut raw = vec![0.0; mesh.faces.len()];
        raw[hit] = 1.0;
        let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
        let dir = centroids[hit].normalize().as_dvec3();
        let (mut h, mut g) = (Vec::new(), Vec::new());
        for (f, c) in centroids.iter().enumerate() {
            let gd = c.normalize().as_dvec3().dot(dir).clamp(-1.0, 1.0).acos();
            if gd < 4.0 * sigma {
                h.push(out[f]);
                g.push((-gd * gd / (2.0 * sigma * sigma)).exp());
            }
        }
        let cc = pearson(&h, &g);
        println!("sphere: CC {cc:.5}, peak {:.4}", out[hit]);
        assert!(cc > 0.99, "CC {cc}");
        assert!((out[hit] - 1.0).abs() < 0.2, "peak {}", out[hit]);
    }

    #[test]
    fn heat_of_no_hits_is_zero_and_bad_input_stays_finite() {
        let mesh = grid_plane(1.0, 20);
        let topo = Topology::build(&mesh);
        let zero = heat_diffuse(&mesh, &topo, &vec![0.0; mesh.faces.len()], 0.03, 4);
        assert!(zero.iter().all(|&v| v == 0.0));
        // Too short, NaN and infinite input: treated as 0, nothing panics.
        let mut raw = vec![0.0; 10];
        raw[3] = f64::NAN;
        raw[4] = f64::INFINITY;
        raw[5] = 2.0;
        let out = heat_diffuse(&mesh, &topo, &raw, 0.03, 4);
        assert_eq!(out.len(), mesh.faces.len());
        assert!(out.iter().all(|v| v.is_finite() && *v >= 0.0));
        assert!(out[5] > 0.0);
        // sigma 0: the delta kernel.
        let delta = heat_diffuse(&mesh, &topo, &raw, 0.0, 4);
        assert_eq!(delta[5], 2.0);
        assert_eq!(delta[3], 0.0);
    }

    #[test]
    fn heat_handles_degenerate_faces_and_keeps_components_apart() {
        let mut mesh = demo_scene();
        let n0 = mesh.positions.len() as u32;
        // A repeated-vertex face on existing vertices, a zero-area (collinear) face on new
        // vertices, a sliver, and an isolated vertex.
        mesh.faces.push([0, 0, 1]);
        mesh.positions.extend([
            Vec3::new(2.0, 0.0, 0.0),
            Vec3::new(2.1, 0.0, 0.0),
            Vec3::new(2.2, 0.0, 0.0),
            Vec3::new(3.0, 0.0, 0.0),
            Vec3::new(3.1, 0.0, 0.0),
            Vec3::new(3.05, 1e-9, 0.0),
            Vec3::new(9.0, 9.0, 9.0),
        ]);
        mesh.faces.push([n0, n0 + 1, n0 + 2]);
        mesh.faces.push([n0 + 3, n0 + 4, n0 + 5]);
        let topo = Topology::build(&mesh);
        let sigma = 0.02 * mesh.aabb_diagonal() as f64;
        let nf = mesh.faces.len();
        let comp = &topo.face_component;
        // Hits everywhere, degenerate faces included: all finite.
        let mut rng = Rng(3);
        let mut raw = vec![0.0; nf];
        for _ in 0..5000 {
            raw[rng.below(nf)] += 1.0;
        }
        raw[nf - 3..].iter_mut().for_each(|v| *v = 4.0);
        let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
        assert!(out.iter().all(|v| v.is_finite() && *v >= 0.0));
        // Hits on one component only (the upper stacked plate's): no other component gets any.
        let target = comp[nf - 4 - 900]; // a face of the last plate pair (30 x 30 x 2 per plate)
        let mut raw = vec![0.0; nf];
        for f in 0..nf {
            if comp[f] == target && rng.below(10) == 0 {
                raw[f] = 1.0;
            }
        }
        let out = heat_diffuse(&mesh, &topo, &raw, sigma, 4);
        let inside: f64 = (0..nf).filter(|&f| comp[f] == target).map(|f| out[f]).sum();
        let outside = (0..nf)
            .filter(|&f| comp[f] != target)
            .map(|f| out[f])
            .fold(0.0, f64::max);
        assert!(inside > 0.0);
        assert_eq!(outside, 0.0, "signal crossed components");
    }

    #[test]
    fn heat_does_not_pass_through_a_vertex_shared_by_two_components() {
        // Two squares touching at one corner (a bow-tie): two components for the face
        // adjacency, one vertex for a naive Laplacian.
        let mut mesh = grid_plane(0.2, 10);
        let corner = mesh.positions.len() as u32 - 1; // (+0.1, +0.1)
        let other =
            grid_plane(0.2, 10).transformed(1.0, glam::Quat::IDENTITY, Vec3::new(0.2, 0.2, 0.0));
        let base = mesh.positions.len() as u32;
        mesh.append(&other);
        for face in mesh.faces.iter_mut().skip(200) {
            for v in face.iter_mut() {
                if *v == base {
                    *v = corner; // the other square's (-0.1, -0.1) corner, welded
                }
            }
        }
        let topo = Topology::build(&mesh);
        assert_eq!(topo.stats.components, 2);
        let mut raw = vec![0.0; mesh.faces.len()];
        raw[199] = 5.0; // the first square's face at the shared corner
        let out = heat_diffuse(&mesh, &topo, &raw, 0.02, 4);
        assert!(out[199] > 0.1);
        assert!(
            out[200..].iter().all(|&v| v == 0.0),
            "heat crossed the shared vertex"
        );
    }

    #[test]
    fn heat_cholesky_and_cg_solve_the_same_system() {
        let mesh = icosphere(1.0, 3);
        let system = System::assemble(&mesh, &[], None);
        let matrix = LowerCsc::of(&system, 0.01);
        let Some(llt) = matrix.cholesky(Some(nested_dissection(&system, &mesh.positions))) else {
            panic!("the SPD matrix did not factorise");
        };
        let mut rng = Rng(11);
        let b: Vec<f64> = (0..system.mass.len())
            .map(|_| rng.below(1000) as f64 / 1000.0)
            .collect();
        let (mut x1, mut x2) = (b.clone(), b.clone());
        Solver::Cholesky(Box::new(llt)).solve(&mut x1);
        matrix.cg_solve(&mut x2);
        let err = x1
            .iter()
            .zip(&x2)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let scale = x1.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(err < 1e-8 * scale, "{err} vs {scale}");
        // And the solution solves the system.
        let mut ax = vec![0.0; b.len()];
        matrix.mul(&x1, &mut ax);
        let res = ax
            .iter()
            .zip(&b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(res < 1e-10, "residual {res}");
    }

    #[test]
    fn heat_does_not_depend_on_the_thread_count() {
        let mesh = icosphere(1.0, 5);
        let topo = Topology::build(&mesh);
        let mut rng = Rng(13);
        let mut raw = vec![0.0; mesh.faces.len()];
        for _ in 0..3000 {
            raw[rng.below(mesh.faces.len())] += 1.0;
        }
        let run = |threads: usize| {
            let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
                panic!("no thread pool");
            };
            pool.install(|| heat_diffuse(&mesh, &topo, &raw, 0.05, 4))
        };
        let one = run(1);
        assert!(one.iter().any(|&v| v > 0.0));
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
    }

    /// Timing on real meshes (printed, not asserted); skipped when shared/meshes is absent.
    #[test]
    fn heat_timing_on_real_meshes() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/meshes");
        for name in ["200k_300k/igea.ply", "gt900k/igea_loop1.ply"] {
            let path = root.join(name);
            if !path.exists() {
                println!("skipping {name}: {} not found", path.display());
                continue;
            }
            let Ok(prepared) = meshgaze_mesh::PreparedMesh::open(&path, &Default::default()) else {
                panic!("cannot load {}", path.display());
            };
            let (mesh, topo) = (&prepared.mesh, &prepared.topology);
            let nf = mesh.faces.len();
            let mut rng = Rng(5);
            let mut raw = vec![0.0; nf];
            for _ in 0..3000 {
                raw[rng.below(nf)] += 1.0;
            }
            let sigma = 0.02 * mesh.aabb_diagonal() as f64;
            let start = Instant::now();
            let out = heat_diffuse(mesh, topo, &raw, sigma, 4);
            let secs = start.elapsed().as_secs_f64();
            println!(
                "heat_diffuse {name}: {nf} faces, {} vertices: {secs:.3} s",
                mesh.positions.len()
            );
            assert!(out.iter().all(|v| v.is_finite()));
            let areas = mesh.face_areas();
            let total: f64 = out.iter().zip(&areas).map(|(v, a)| v * a).sum();
            let expected = std::f64::consts::TAU * sigma * sigma * 3000.0;
            println!("  mass ratio {:.5}", total / expected);
        }
    }
}

//! Eq. 9's kernel mass around each hit, `Z = integral of exp(-d^2 / (2 sigma^2)) dA`: the
//! factor that puts the normalised heat kernel on Eq. 9's scale.

use glam::DVec3;
use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;
use rustc_hash::FxHashMap;

use crate::kernel::REACH_SIGMAS;

/// Share of a flat disc's Gaussian mass `2 pi sigma^2` within [`REACH_SIGMAS`] sigma:
/// `1 - exp(-REACH_SIGMAS^2 / 2) = 1 - exp(-4.5)`.
pub(crate) const FLAT_SHARE_3_SIGMA: f64 = 0.988_891_003_461_758_4;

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
/// of side sigma / 4 (per component); a group's Z is evaluated at its hits' `values`-weighted
/// mean centroid `p` and shared by them (the heat mode passes every face with its area, so that
/// Z does not depend on the hits). One search per cell serves the groups in it: it reaches the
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
/// than a cell may share cells; that can only raise Z, up to the cap.
///
/// [`crate::reference::kernel_mass_fine`] is the same sum over cells of side sigma / 4 without the second-moment
/// term, one search per group (16 times the work with dense hits); the two agree within 1% of
/// `2 pi sigma^2` (test `heat_kernel_mass_matches_the_fine_sum`).
pub(crate) fn kernel_mass(hits: &Hits) -> Vec<f64> {
    let Hits {
        mesh,
        topology,
        values,
        sigma,
    } = *hits;
    let flat = std::f64::consts::TAU * sigma * sigma;
    // === Cells and hit groups
    let lumped = lump(mesh, topology, values, sigma);
    // === The Gaussian's Taylor terms per cell
    let cells = taylor_cells(&lumped.moments, sigma);
    let (offsets, adjacency) = cell_adjacency(topology, &lumped.cell_of, cells.len());
    // === One search per cell with groups
    let z_of_group = group_masses(&lumped.groups, &cells, &offsets, &adjacency, sigma);
    values
        .iter()
        .zip(&lumped.group_of)
        .map(|(&v, &g)| {
            if v != 0.0 {
                z_of_group.get(g as usize).copied().unwrap_or(flat)
            } else {
                0.0
            }
        })
        .collect()
}

/// Area and first and second moments of a summation cell, about the cell's grid corner (so
/// that the central moments keep their precision far from the origin).
#[derive(Clone, Copy, Default)]
struct Moments {
    area: f64,
    corner: DVec3,
    first: DVec3,
    /// xx, yy, zz, xy, xz, yz
    second: [f64; 6],
}

/// The faces lumped into summation cells and the hits grouped, by [`lump`].
struct Lumped {
    /// Summation cell of each face.
    cell_of: Vec<u32>,
    moments: Vec<Moments>,
    /// Hit group of each face (`u32::MAX` without hits).
    group_of: Vec<u32>,
    /// Per group: its summation cell, weight and weighted centroid sum.
    groups: Vec<(u32, f64, DVec3)>,
}

/// Lumps the faces into summation cells of side
/// [`KERNEL_SUM_CELL_SIGMAS`] sigma per component, and the hits into groups by cells of side
/// [`KERNEL_CELL_SIGMAS`] sigma.
fn lump(mesh: &Mesh, topology: &Topology, values: &[f64], sigma: f64) -> Lumped {
    let nf = mesh.faces.len();
    let fine_side = KERNEL_CELL_SIGMAS * sigma;
    let side = KERNEL_SUM_CELL_SIGMAS * sigma;
    let ratio = (KERNEL_SUM_CELL_SIGMAS / KERNEL_CELL_SIGMAS).round() as i64;
    let per_face = face_cells(mesh, fine_side);
    type Key = (u32, i64, i64, i64);
    let mut ids: FxHashMap<Key, u32> = FxHashMap::default();
    let mut cell_of = vec![0; nf];
    let mut moments: Vec<Moments> = Vec::new();
    // Hit groups: (component, fine cell) -> index.
    let mut group_ids: FxHashMap<Key, u32> = FxHashMap::default();
    let mut group_of = vec![u32::MAX; nf];
    let mut groups: Vec<(u32, f64, DVec3)> = Vec::new();
    // Consecutive faces mostly share their cell: remember the last one.
    let mut last: Option<(Key, u32)> = None;
    for f in 0..nf {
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
    Lumped {
        cell_of,
        moments,
        group_of,
        groups,
    }
}

/// Per face (in parallel): centroid, area (0 where not finite) and grid cell of side `side`.
fn face_cells(mesh: &Mesh, side: f64) -> Vec<(DVec3, f64, [i64; 3])> {
    (0..mesh.faces.len())
        .into_par_iter()
        .map(|f| {
            let [a, b, c] = mesh.faces[f].map(|i| {
                mesh.positions
                    .get(i as usize)
                    .map_or(DVec3::ZERO, |p| p.as_dvec3())
            });
            let x = (a + b + c) / 3.0;
            let area = 0.5 * (b - a).cross(c - a).length();
            let q = (x / side).floor();
            (
                x,
                if area.is_finite() { area } else { 0.0 },
                [q.x as i64, q.y as i64, q.z as i64],
            )
        })
        .collect()
}

/// Per cell: centroid, and the Gaussian's Taylor terms at it (see [`Cell`]).
fn taylor_cells(moments: &[Moments], sigma: f64) -> Vec<Cell> {
    let inv_s2 = 1.0 / (sigma * sigma);
    moments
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
        .collect()
}

/// Z of each hit group (`groups` as in [`Lumped`]). One search per cell for all its groups:
/// the cells reached from it through cells within the reach of a group (a ball around the
/// groups' centre), then per group the sum over the reached cells within reach of it.
fn group_masses(
    groups: &[(u32, f64, DVec3)],
    cells: &[Cell],
    offsets: &[u32],
    adjacency: &[u32],
    sigma: f64,
) -> Vec<f64> {
    let nc = cells.len();
    let flat = std::f64::consts::TAU * sigma * sigma;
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
    let reach2 = (REACH_SIGMAS * sigma).powi(2);
    let inv2s2 = 1.0 / (2.0 * sigma * sigma);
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
                let reach = REACH_SIGMAS * sigma + spread;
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
                        let sum = meshgaze_core::lanes::dispatch(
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
    z_of_group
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
            self.x.push(FAR_AWAY);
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
                let g = meshgaze_core::lanes::exp_neg_f64(-d2 * inv2s2);
                acc[k] += if d2 <= reach2 { (a[k] + quq) * g } else { 0.0 };
            }
        }
        acc.iter().sum()
    }
}

/// Where padding cells sit (beyond any reach, their Gaussian underflows to 0).
const FAR_AWAY: f64 = 1e30;

/// Lanes of [`ReachedCells::sum`]; the arrays are padded to a multiple with empty cells far away.
const REACHED_LANES: usize = 8;

/// The adjacency of cells (`cell_of[f]` per face) through shared face edges, as CSR: cell `c`'s
/// neighbours are `adjacency[offsets[c]..offsets[c + 1]]`, sorted.
pub(crate) fn cell_adjacency(
    topology: &Topology,
    cell_of: &[u32],
    nc: usize,
) -> (Vec<u32>, Vec<u32>) {
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    for (f, &cf) in cell_of.iter().enumerate() {
        for n in topology.face_neighbors.row(f) {
            if let Some(&cg) = cell_of.get(n.face as usize) {
                if cg != cf {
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

/// What a kernel mass is found from: the mesh, a weight per face (S_raw, or the heat mode's
/// areas) and sigma.
#[derive(Clone, Copy)]
pub(crate) struct Hits<'a> {
    pub(crate) mesh: &'a Mesh,
    pub(crate) topology: &'a Topology,
    pub(crate) values: &'a [f64],
    pub(crate) sigma: f64,
}

/// Z = `flat` for every hit face, when `topology` does not describe `mesh` and no cells can be
/// formed: what the driver falls back to whatever the kernel mass.
pub(crate) fn flat_kernel_mass(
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
pub(crate) fn kernel_mass_of_sum(sum: f64, flat: f64) -> f64 {
    let z = sum / FLAT_SHARE_3_SIGMA;
    if z.is_finite() && z > 0.0 {
        z.min(flat)
    } else {
        flat
    }
}

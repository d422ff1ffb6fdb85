//! HCD in heat mode: the Gaussian of geodesic distance of Eq. 9 realised as the surface heat
//! kernel. On a surface, heat diffusing for time t from a point spreads as
//! `exp(-d^2 / (4 t)) / (4 pi t)` to leading order in the geodesic distance d, so with
//! t = sigma^2 / 2 it is Eq. 9's Gaussian divided by its 2-D integral 2 pi sigma^2 on a flat
//! surface; near boundaries, on thin or small parts the Gaussian's mass is smaller while heat's
//! stays 1, and each hit's heat is scaled by its own kernel mass ([`kernel_mass`]). Heat flows
//! only along the surface (through the cotangent Laplacian's entries, with a vertex shared by
//! two components split in two), so it never crosses a gap between parts that touch only in
//! space.
//!
//! The steps, one module each:
//! - [`laplacian`]: linear finite elements on the vertices, the cotangent Laplacian `L`
//!   (Pinkall and Polthier 1993) and the lumped mass `M` (Meyer et al. 2003, as in the heat
//!   method of Crane et al. 2013);
//! - [`resolvent`]: `exp(-t M^-1 L)` as a fitted polynomial in the resolvent
//!   `R = (M + tau L)^-1 M` (Moret and Novati 2004). Every application of `R` is one solve with
//!   the same matrix, so one sparse Cholesky factorisation of `M + tau L`
//!   ([`crate::sparse::cholesky`], in the order of [`crate::sparse::nested_dissection`]) serves
//!   all `steps` solves, like `steps` backward-Euler steps (the special case `p(r) = r^steps`,
//!   `tau = t / steps`) but far more accurately for the same cost;
//! - [`kernel_mass`]: each hit's Gaussian mass on the surface, which puts heat on Eq. 9's scale;
//! - [`support`]: the faces within reach of a hit, the only ones solved for when they are few.

mod kernel_mass;
mod laplacian;
mod resolvent;
mod support;
#[cfg(test)]
mod tests;

use std::sync::OnceLock;

use meshgaze_mesh::{Mesh, Topology};
use rayon::prelude::*;

pub(crate) use kernel_mass::{cell_adjacency, kernel_mass, kernel_mass_of_sum, Hits};

use kernel_mass::flat_kernel_mass;

use crate::sparse::nested_dissection::nested_dissection;
use crate::sparse::{Analysed, Solver};
use crate::timing::{Phase, Stopwatch};
use laplacian::CotanLaplacian;
use resolvent::{apply_polynomial, resolvent_polynomial};
use support::{support, SUPPORT_SIGMAS};

/// More solves than this buy nothing: the fit is then far below the mesh's own error.
pub(crate) const MAX_STEPS: usize = 32;

/// A kernel mass: Z per face (see [`kernel_mass`]).
pub(crate) type KernelMassFn = fn(&Hits) -> Vec<f64>;

/// How [`diffuse_with_options`] runs: restricted to the hits' [`support`] or not, the
/// integrator and the kernel mass.
#[derive(Clone, Copy)]
pub(crate) struct HeatOptions {
    pub(crate) restrict: bool,
    pub(crate) integrator: Integrator,
    pub(crate) mass: KernelMassFn,
}

impl HeatOptions {
    /// The heat mode's: the support, the fitted polynomial with `steps` solves (1 to
    /// [`MAX_STEPS`]) and [`kernel_mass`].
    pub(crate) fn fitted(steps: u32) -> Self {
        HeatOptions {
            restrict: true,
            integrator: Integrator::Fitted((steps as usize).clamp(1, MAX_STEPS)),
            mass: kernel_mass,
        }
    }
}

/// How `exp(-t M^-1 L)` is approximated; both use `n` solves of one factorisation.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Integrator {
    /// The fitted resolvent polynomial of [`resolvent_polynomial`].
    Fitted(usize),
    /// `n` backward-Euler steps of `t / n` (kept for comparison in the tests).
    #[cfg_attr(not(test), allow(dead_code))]
    BackwardEuler(usize),
}

/// Eq. 9 with the Gaussian of geodesic distance realised as the surface heat kernel,
/// t = sigma^2/2.
///
/// `face_values` is S_raw per face (Eq. 8, hit counts as f64; missing or non-finite entries count
/// as 0) and `sigma_length` the kernel's sigma in mesh units (`params.sigma * aabb_diagonal`). The result is
/// per-face S_diff on Eq. 9's scale, `sum_c S_raw(c) exp(-d^2 / (2 sigma^2))`: the heat from
/// each hit carries the Gaussian's mass around it ([`kernel_mass`]; on a flat surface its 2-D
/// integral 2 pi sigma^2), so that one hit peaks at about 1 on its own face, on open surfaces
/// and also at boundaries, on thin tubes and on parts smaller than the kernel. On a flat
/// surface the total `sum_f S_diff(f) area(f)` is `2 pi sigma^2 * sum_c S_raw(c)`. Unlike Eq. 9
/// the kernel is not cut at 3 sigma (heat has no hard front; beyond it the Gaussian is below
/// 1.1 % of its peak).
///
/// The phases [`diffuse_with_options`] reports: support, operators, kernel masses and
/// analysis, factorisation, solves, face values (when the operators are made, they and the
/// kernel masses and analysis run beside each other and end together).
pub(crate) const PHASES: u64 = 6;

/// Each face's S_raw goes to its three vertices (1/3 each), diffuses for t = sigma^2 / 2 with
/// `steps` solves (1 to 32; 4 is a good default, 6 is more accurate for 50 % more solve time)
/// of one Cholesky factorisation (see the module doc), and each face reads the mean of its
/// three vertex values. Degenerate faces carry no area or stiffness; they read their vertices
/// like any other face (0 where they form a component of their own), and mass put on a vertex
/// with no area is dropped. Values are clamped at 0: from 5 steps on the fit rings slightly
/// below 0 in the far tail (-3e-4 of the peak).
///
/// `options` say how (see [`HeatOptions::fitted`] for the heat mode's); with `phases`, the wall
/// and CPU time of each phase are appended there; `progress(phase, PHASES)` is called as each
/// of the [`PHASES`] phases ends.
pub(crate) fn diffuse_with_options(
    mesh: &Mesh,
    topology: &Topology,
    face_values: &[f64],
    sigma_length: f64,
    options: HeatOptions,
    phases: Option<&mut Vec<Phase>>,
    progress: &dyn Fn(u64, u64),
) -> Vec<f64> {
    HeatKernel::new(mesh, topology, sigma_length, options).diffuse(face_values, phases, progress)
}

/// What the heat mode needs that does not depend on the hits, built once per mesh and kernel:
/// the cotangent Laplacian of the whole mesh and the Cholesky factorisation of `M + tau L`,
/// both made on first use by a map whose support is the whole mesh (a restricted support has
/// an operator of its own). `Sync`, so maps of one mesh may be built in parallel.
pub(crate) struct HeatKernel<'a> {
    mesh: &'a Mesh,
    topology: &'a Topology,
    sigma_length: f64,
    options: HeatOptions,
    /// The resolvent's shift and the polynomial's coefficients.
    tau: f64,
    coeffs: Vec<f64>,
    whole: OnceLock<Operator>,
    /// Z per face ([`kernel_mass`] with every face a source), made by the first map.
    masses: OnceLock<Vec<f64>>,
}

/// The Laplacian of a region and the factorised resolvent matrix.
struct Operator {
    laplacian: CotanLaplacian,
    solver: Solver,
}

impl<'a> HeatKernel<'a> {
    /// The heat kernel with t = `sigma_length`^2 / 2 (mesh units) on `mesh`, run as `options` say.
    pub(crate) fn new(
        mesh: &'a Mesh,
        topology: &'a Topology,
        sigma_length: f64,
        options: HeatOptions,
    ) -> Self {
        let t = 0.5 * sigma_length * sigma_length;
        // Backward Euler: n steps of t / n.
        let (tau, coeffs) = match options.integrator {
            Integrator::Fitted(m) => {
                let (a, coeffs) = resolvent_polynomial(m);
                (t / a, coeffs)
            }
            Integrator::BackwardEuler(n) => (t / n.max(1) as f64, Vec::new()),
        };
        HeatKernel {
            mesh,
            topology,
            sigma_length,
            options,
            tau,
            coeffs,
            whole: OnceLock::new(),
            masses: OnceLock::new(),
        }
    }

    /// Eq. 9's kernel mass Z of every face, independent of the hits: each group of faces (a
    /// cell of side sigma / 4, see [`kernel_mass`]) shares the Z at its area-weighted centroid,
    /// so every map of the mesh reads the same Z, made once.
    fn kernel_masses(&self) -> &[f64] {
        self.masses.get_or_init(|| {
            let (mesh, topology, sigma) = (self.mesh, self.topology, self.sigma_length);
            let weights = centroid_weights(mesh);
            let flat = std::f64::consts::TAU * sigma * sigma;
            flat_kernel_mass(mesh, topology, &weights, flat).unwrap_or_else(|| {
                (self.options.mass)(&Hits {
                    mesh,
                    topology,
                    values: &weights,
                    sigma,
                })
            })
        })
    }

    /// S_diff per face from S_raw per face, as [`diffuse_with_options`] says.
    pub(crate) fn diffuse(
        &self,
        face_values: &[f64],
        phases: Option<&mut Vec<Phase>>,
        progress: &dyn Fn(u64, u64),
    ) -> Vec<f64> {
        let (mesh, topology, sigma_length) = (self.mesh, self.topology, self.sigma_length);
        let HeatOptions {
            restrict,
            integrator,
            ..
        } = self.options;
        let mut clock = Stopwatch::new(phases);
        let nf = mesh.faces.len();
        let value = |f: usize| {
            let v = face_values.get(f).copied().unwrap_or(0.0);
            if v.is_finite() {
                v
            } else {
                0.0
            }
        };
        if !(sigma_length.is_finite() && sigma_length > 0.0) {
            // sigma -> 0: the kernel is a delta, S_diff = S_raw.
            return (0..nf).map(value).collect();
        }
        let values: Vec<f64> = (0..nf).map(value).collect();
        if values.iter().all(|&v| v == 0.0) {
            return vec![0.0; nf];
        }
        // === Support and operators
        let region = if restrict {
            support(mesh, &values, SUPPORT_SIGMAS * sigma_length)
        } else {
            None
        };
        clock.lap("support");
        progress(1, PHASES);
        let (tau, coeffs) = (self.tau, &self.coeffs[..]);
        let cached = if region.is_none() {
            self.whole.get()
        } else {
            None
        };
        // === Kernel masses (once per mesh), beside the operator, the ordering and the symbolic
        // analysis
        let fresh;
        let (operator, z) = match cached {
            Some(operator) => {
                clock.lap("cotan Laplacian, lumped mass");
                progress(2, PHASES);
                let z = self.kernel_masses();
                clock.lap("kernel masses | ordering, symbolic analysis");
                progress(3, PHASES);
                (operator, z)
            }
            None => {
                // The kernel masses depend on neither the operator nor its analysis: they run
                // beside both, whose critical path is mostly sequential (faer's symbolic
                // analysis, the top levels of the ordering). The vertex rows of the topology
                // that the map stage reads next (Eqs. 10-11; built once, on first use) are
                // built on that side too, where a thread would otherwise wait.
                let (z, (laplacian, analysed)) = rayon::join(
                    || {
                        let z = self.kernel_masses();
                        let _ = (&*topology.vertex_faces, &*topology.vertex_neighbors);
                        z
                    },
                    || {
                        let laplacian = CotanLaplacian::assemble(
                            mesh,
                            &topology.face_component,
                            region.as_deref(),
                        );
                        let analysed = analyse(mesh, &laplacian, tau);
                        (laplacian, analysed)
                    },
                );
                // One phase of the stopwatch for the two of the progress report.
                clock.lap("kernel masses | cotan Laplacian, ordering, symbolic analysis");
                progress(2, PHASES);
                progress(3, PHASES);
                // === Numeric factorisation: the whole mesh's is kept for the next maps.
                let made = Operator {
                    laplacian,
                    solver: analysed.factorize(),
                };
                let operator = if region.is_none() {
                    self.whole.get_or_init(|| made)
                } else {
                    fresh = made;
                    &fresh
                };
                (operator, z)
            }
        };
        clock.lap("numeric factorisation");
        progress(4, PHASES);
        // === Solves
        let rhs = heat_sources(&operator.laplacian, &values, z);
        let density = propagate(
            &operator.solver,
            &operator.laplacian.lumped_mass,
            rhs,
            integrator,
            coeffs,
        );
        clock.lap("solves");
        progress(5, PHASES);
        // === Faces read their corners
        let out = corner_means(&operator.laplacian, &density);
        clock.lap("face values");
        progress(6, PHASES);
        out
    }
}

/// Each face's weight in its group's centroid: its area, and a tiny positive weight for faces
/// without one (so that they too get a Z, from their group's other faces).
fn centroid_weights(mesh: &Mesh) -> Vec<f64> {
    let areas: Vec<f64> = mesh
        .face_areas()
        .iter()
        .map(|&a| if a.is_finite() && a > 0.0 { a } else { 0.0 })
        .collect();
    let positive = areas.iter().filter(|&&a| a > 0.0).count();
    let typical = if positive > 0 {
        areas.iter().sum::<f64>() / positive as f64
    } else {
        1.0
    };
    areas
        .into_iter()
        .map(|a| if a > 0.0 { a } else { 1e-12 * typical })
        .collect()
}

/// The ordering of the vertices (nested dissection at their positions) and the symbolic
/// Cholesky analysis of the resolvent's matrix `M + tau L`.
fn analyse(mesh: &Mesh, laplacian: &CotanLaplacian, tau: f64) -> Analysed {
    let positions: Vec<glam::Vec3> = laplacian
        .vertex
        .iter()
        .map(|&v| mesh.positions[v as usize])
        .collect();
    let matrix = laplacian.shifted(tau);
    let (offsets, adjacency) = matrix.graph();
    let order = nested_dissection(&offsets, &adjacency, &positions);
    Solver::analyse(matrix, &order)
}

/// The density after time t from `rhs = M u0`: the fitted resolvent polynomial (`coeffs`) or
/// backward Euler, `integrator`'s solves with `solver`.
fn propagate(
    solver: &Solver,
    lumped_mass: &[f64],
    rhs: Vec<f64>,
    integrator: Integrator,
    coeffs: &[f64],
) -> Vec<f64> {
    match integrator {
        Integrator::Fitted(_) => apply_polynomial(solver, lumped_mass, rhs, coeffs),
        Integrator::BackwardEuler(n) => {
            let mut u = rhs;
            solver.solve(&mut u);
            for _ in 1..n.max(1) {
                u.iter_mut().zip(lumped_mass).for_each(|(x, m)| *x *= m);
                solver.solve(&mut u);
            }
            u
        }
    }
}

/// Each face's value: the mean of its corners' densities, clamped at 0 (0 for faces not solved
/// for).
fn corner_means(laplacian: &CotanLaplacian, density: &[f64]) -> Vec<f64> {
    laplacian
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

/// The right-hand side `M u0`: each hit's mass, S_raw times its kernel mass Z, onto the face's
/// vertices, a third each. Vertices without area cannot hold a density.
fn heat_sources(laplacian: &CotanLaplacian, values: &[f64], z: &[f64]) -> Vec<f64> {
    let mut rhs = vec![0.0; laplacian.lumped_mass.len()];
    for ((corners, &v), &zf) in laplacian.corners.iter().zip(values).zip(z) {
        if v != 0.0 {
            for &l in corners {
                if let Some(b) = rhs.get_mut(l as usize) {
                    *b += v * zf / 3.0;
                }
            }
        }
    }
    for (b, &m) in rhs.iter_mut().zip(&laplacian.lumped_mass) {
        if m <= 0.0 {
            *b = 0.0;
        }
    }
    rhs
}

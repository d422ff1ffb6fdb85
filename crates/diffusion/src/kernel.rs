//! The Gaussian kernel of Eq. 9 summed over the sources of one cluster.

/// Eq. 9's cut-off in sigma: the kernel reaches `d_max = 3 sigma_2`, where the Gaussian is
/// `exp(-4.5)`, 1.1 % of its peak.
pub(crate) const REACH_SIGMAS: f64 = 3.0;

/// The highest degree of a [`TangentExpansion`] (the evaluation tables hold 32 rows).
pub(crate) const MAX_TANGENT_ORDER: usize = 31;

/// Adds sparse per-cluster results `(face, value)` into `out` in the given order, so a sum
/// computed in parallel is the same for any number of threads.
pub(crate) fn add_parts(out: &mut [f64], parts: Vec<Vec<(u32, f64)>>) {
    for part in parts {
        for (f, v) in part {
            out[f as usize] += v;
        }
    }
}

/// Sources of one cluster: positions (or tangent offsets) and masses.
#[derive(Debug, Clone, Default)]
pub(crate) struct Sources {
    points: Vec<[f64; 3]>,
    masses: Vec<f64>,
}

impl Sources {
    pub(crate) fn push(&mut self, p: [f64; 3], mass: f64) {
        self.points.push(p);
        self.masses.push(mass);
    }

    pub(crate) fn len(&self) -> usize {
        self.masses.len()
    }

    pub(crate) fn points(&self) -> &[[f64; 3]] {
        &self.points
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.masses.is_empty()
    }

    /// The largest distance of a source from the origin.
    pub(crate) fn radius(&self) -> f64 {
        self.points
            .iter()
            .map(|p| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt())
            .fold(0.0, f64::max)
    }

    /// The truncated Taylor expansion of this cluster's kernel sum in the tangent plane spanned
    /// by the unit vectors `e1`, `e2`, for offsets measured in units of `sigma` (see
    /// [`TangentExpansion`]). Degrees up to [`MAX_TANGENT_ORDER`].
    pub(crate) fn tangent_expansion(
        &self,
        e1: [f64; 3],
        e2: [f64; 3],
        sigma: f64,
        order: usize,
    ) -> TangentExpansion {
        assert!(
            order <= MAX_TANGENT_ORDER,
            "expansion degree {order} above {MAX_TANGENT_ORDER}"
        );
        let mut fact = vec![1.0f64; order + 1];
        for k in 1..=order {
            fact[k] = fact[k - 1] * k as f64;
        }
        let mut coeffs = vec![0.0; (order + 1) * (order + 2) / 2];
        let (mut px, mut py) = (vec![0.0; order + 1], vec![0.0; order + 1]);
        for (x, &m) in self.points.iter().zip(&self.masses) {
            let dx = (x[0] * e1[0] + x[1] * e1[1] + x[2] * e1[2]) / sigma;
            let dy = (x[0] * e2[0] + x[1] * e2[1] + x[2] * e2[2]) / sigma;
            let w = m * (-(dx * dx + dy * dy) / 2.0).exp();
            px[0] = 1.0;
            py[0] = 1.0;
            for k in 1..=order {
                px[k] = px[k - 1] * dx;
                py[k] = py[k - 1] * dy;
            }
            let mut idx = 0;
            for i in 0..=order {
                for j in 0..=order - i {
                    coeffs[idx] += w * px[i] * py[j] / (fact[i] * fact[j]);
                    idx += 1;
                }
            }
        }
        TangentExpansion {
            coeffs,
            order,
            e1,
            e2,
            sigma,
        }
    }

    /// `sum_c m_c exp(-|p - x_c|^2 * inv2s2)` over sources with `|p - x_c|^2 <= cut2`.
    #[inline]
    pub(crate) fn kernel_sum(&self, p: [f64; 3], inv2s2: f64, cut2: f64) -> f64 {
        let mut total = 0.0;
        for (x, &m) in self.points.iter().zip(&self.masses) {
            let (dx, dy, dz) = (p[0] - x[0], p[1] - x[1], p[2] - x[2]);
            let d2 = dx * dx + dy * dy + dz * dz;
            if d2 <= cut2 {
                total += m * (-d2 * inv2s2).exp();
            }
        }
        total
    }
}

/// `sum_c w_c exp(a . delta_c)` expanded to total degree `order` in the tangent offsets
/// `delta_c` (in units of sigma): with `u` the target's tangent offset, the kernel sum is
/// `exp(-|a|^2 / 2) * sum_{i+j<=p} M_ij a_x^i a_y^j`, `a = u / sigma`,
/// `M_ij = sum_c w_c dx^i dy^j / (i! j!)`, `w_c = m_c exp(-|delta_c|^2 / 2)`. The remainder is at
/// most `x^(p+1) / (p+1)! * e^x` of the cluster's mass times the kernel at `a`, where
/// `x = |a| |delta|_max`: for `|a| <= 3.5` and `|delta| <= 0.5` (radius sigma / 2) and `p = 10`,
/// below 7e-5. This is the Taylor factorisation of the improved fast Gauss transform (Yang,
/// Duraiswami and Gumerov, 2003; after Greengard and Strain's fast Gauss transform, 1991), in
/// the two tangent dimensions.
#[derive(Debug, Clone)]
pub(crate) struct TangentExpansion {
    coeffs: Vec<f64>,
    order: usize,
    e1: [f64; 3],
    e2: [f64; 3],
    sigma: f64,
}

impl TangentExpansion {
    /// The kernel sum at tangent offset `u` (mesh units, 3-D, in the plane of `e1`, `e2`).
    #[inline]
    pub(crate) fn eval(&self, u: [f64; 3]) -> f64 {
        let ax = (u[0] * self.e1[0] + u[1] * self.e1[1] + u[2] * self.e1[2]) / self.sigma;
        let ay = (u[0] * self.e2[0] + u[1] * self.e2[1] + u[2] * self.e2[2]) / self.sigma;
        let p = self.order;
        let mut pys = [0.0f64; 32];
        pys[0] = 1.0;
        for k in 1..=p {
            pys[k] = pys[k - 1] * ay;
        }
        let (mut total, mut pxi, mut idx) = (0.0, 1.0, 0);
        for i in 0..=p {
            let mut row = 0.0;
            for pj in &pys[..=p - i] {
                row += self.coeffs[idx] * pj;
                idx += 1;
            }
            total += row * pxi;
            pxi *= ax;
        }
        total * (-(ax * ax + ay * ay) / 2.0).exp()
    }

    /// [`Self::eval`] at many tangent offsets, given as coordinates along `e1` and `e2` (mesh
    /// units), into `out`; several offsets at a time with SIMD where the CPU has it. Agrees with
    /// `eval` to rounding (about 1e-13 relative), and gives the same bits on any machine.
    pub(crate) fn eval_many(&self, offsets: &[glam::DVec2], out: &mut [f64]) {
        meshgaze_core::lanes::dispatch(
            #[inline(always)]
            || self.eval_many_lanes(offsets, out),
        )
    }

    #[inline(always)]
    fn eval_many_lanes(&self, offsets: &[glam::DVec2], out: &mut [f64]) {
        const L: usize = 8;
        let p = self.order;
        let inv = 1.0 / self.sigma;
        // Row starts: the coefficients of a_x^i a_y^j, j = 0..=p-i, start at rows[i].
        let mut rows = [0usize; 33];
        for i in 0..p.min(31) {
            rows[i + 1] = rows[i] + (p - i + 1);
        }
        let c = &self.coeffs;
        for (u, o) in offsets.chunks(L).zip(out.chunks_mut(L)) {
            let mut ax = [0.0f64; L];
            let mut ay = [0.0f64; L];
            for k in 0..u.len() {
                ax[k] = u[k].x * inv;
                ay[k] = u[k].y * inv;
            }
            // Horner in a_x over rows, each row a Horner in a_y.
            let mut total = [0.0f64; L];
            for i in (0..=p).rev() {
                let row = &c[rows[i]..rows[i] + (p - i + 1)];
                let mut r = [row[p - i]; L];
                for &cij in row[..p - i].iter().rev() {
                    for k in 0..L {
                        r[k] = r[k] * ay[k] + cij;
                    }
                }
                for k in 0..L {
                    total[k] = total[k] * ax[k] + r[k];
                }
            }
            let mut g = [0.0f64; L];
            for k in 0..L {
                g[k] = meshgaze_core::lanes::exp_neg_f64(-0.5 * (ax[k] * ax[k] + ay[k] * ay[k]));
            }
            for k in 0..o.len() {
                o[k] = total[k] * g[k];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn tangent_expansion_matches_the_direct_sum() {
        let sigma = 0.02;
        let mut s = Sources::default();
        for i in 0..200 {
            let a = i as f64 * 0.61;
            let r = 0.5 * sigma * ((i % 17) as f64 / 17.0);
            s.push([r * a.cos(), r * a.sin(), 0.0], 1.0 + (i % 3) as f64);
        }
        let e = s.tangent_expansion([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], sigma, 10);
        let inv2s2 = 1.0 / (2.0 * sigma * sigma);
        let total_mass = 200.0 * 2.0;
        for k in 0..100 {
            let a = k as f64 * 0.37;
            let d = 3.5 * sigma * (k as f64 / 100.0);
            let u = [d * a.cos(), d * a.sin(), 0.0];
            let exact = s.kernel_sum(u, inv2s2, f64::INFINITY);
            let approx = e.eval(u);
            assert!(
                (exact - approx).abs() < 7e-5 * total_mass,
                "{exact} vs {approx} at {d}"
            );
        }
    }

    /// Degree 8 within 3 sigma of the seed, offsets up to sigma / 2: the remainder bound of
    /// `crate::geodesic::expansion_order`, 5.3e-6 of the mass, holds; `eval_many` agrees with
    /// `eval`.
    #[test]
    fn tangent_expansion_of_degree_8_meets_its_bound() {
        let sigma = 0.02;
        let p = 8;
        // The bound: max over a <= 3 of (a / 2)^(p+1) / (p+1)! exp(a / 2 - a^2 / 2).
        let fact: f64 = (1..=p + 1).map(|k| k as f64).product();
        let bound = (0..=3000)
            .map(|i| {
                let a = 3.0 * i as f64 / 3000.0;
                (a / 2.0).powi(p as i32 + 1) / fact * (a / 2.0 - a * a / 2.0).exp()
            })
            .fold(0.0, f64::max);
        assert!(bound < 5.3e-6, "{bound}");
        let mut s = Sources::default();
        let mut mass = 0.0;
        for i in 0..300 {
            let a = i as f64 * 2.39996;
            // Members on the rim too: the bound's worst case.
            let r = 0.5
                * sigma
                * if i % 4 == 0 {
                    1.0
                } else {
                    (i % 23) as f64 / 23.0
                };
            let m = 1.0 + (i % 5) as f64;
            s.push([r * a.cos(), r * a.sin(), 0.0], m);
            mass += m;
        }
        let e = s.tangent_expansion([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], sigma, p);
        let inv2s2 = 1.0 / (2.0 * sigma * sigma);
        let offsets: Vec<glam::DVec2> = (0..997)
            .map(|k| {
                let a = k as f64 * 0.731;
                let d = 3.0 * sigma * (k as f64 / 996.0).sqrt();
                glam::DVec2::new(d * a.cos(), d * a.sin())
            })
            .collect();
        let mut many = vec![0.0; offsets.len()];
        e.eval_many(&offsets, &mut many);
        let mut worst: f64 = 0.0;
        for (u, &m) in offsets.iter().zip(&many) {
            let exact = s.kernel_sum([u.x, u.y, 0.0], inv2s2, f64::INFINITY);
            worst = worst.max((exact - m).abs() / mass);
            let one = e.eval([u.x, u.y, 0.0]);
            assert!((one - m).abs() <= 1e-12 * (1.0 + one.abs()), "{one} vs {m}");
        }
        println!("degree 8: worst error {worst:.2e} of the mass, bound {bound:.2e}");
        assert!(worst <= bound, "{worst} > {bound}");
    }

    proptest! {
        #[test]
        fn kernel_sum_matches_the_direct_sum(
            pts in proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0, 0.1f64..5.0), 0..40),
            px in -1.0f64..1.0, py in -1.0f64..1.0,
        ) {
            let mut s = Sources::default();
            for &(x, y, z, m) in &pts {
                s.push([x, y, z], m);
            }
            let (inv2s2, cut2) = (1.0 / (2.0 * 0.3f64 * 0.3), 0.81);
            let exact: f64 = pts.iter().map(|&(x, y, z, m)| {
                let d2 = (px - x).powi(2) + (py - y).powi(2) + z * z;
                if d2 <= cut2 { m * (-d2 * inv2s2).exp() } else { 0.0 }
            }).sum();
            let got = s.kernel_sum([px, py, 0.0], inv2s2, cut2);
            prop_assert!((got - exact).abs() <= 1e-12 * (1.0 + exact), "{got} vs {exact}");
        }
    }
}

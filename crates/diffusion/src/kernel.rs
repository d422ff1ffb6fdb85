//! The Gaussian kernel of Eq. 9 summed over the sources of one cluster.

/// Adds sparse per-cluster results `(face, value)` into `out` in the given order, so a sum
/// computed in parallel is the same for any number of threads.
pub fn add_parts(out: &mut [f64], parts: Vec<Vec<(u32, f64)>>) {
    for part in parts {
        for (f, v) in part {
            out[f as usize] += v;
        }
    }
}

/// Sources of one cluster: positions (or tangent offsets) and masses.
#[derive(Debug, Clone, Default)]
pub struct Sources {
    points: Vec<[f64; 3]>,
    masses: Vec<f64>,
}

impl Sources {
    pub fn push(&mut self, p: [f64; 3], mass: f64) {
        self.points.push(p);
        self.masses.push(mass);
    }

    pub fn len(&self) -> usize {
        self.masses.len()
    }

    pub fn is_empty(&self) -> bool {
        self.masses.is_empty()
    }

    /// The truncated Taylor expansion of this cluster's kernel sum in the tangent plane spanned
    /// by the unit vectors `e1`, `e2`, for offsets measured in units of `sigma` (see
    /// [`TangentExpansion`]).
    pub fn tangent_expansion(
        &self,
        e1: [f64; 3],
        e2: [f64; 3],
        sigma: f64,
        order: usize,
    ) -> TangentExpansion {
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
    pub fn kernel_sum(&self, p: [f64; 3], inv2s2: f64, cut2: f64) -> f64 {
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
/// below 7e-5.
#[derive(Debug, Clone)]
pub struct TangentExpansion {
    coeffs: Vec<f64>,
    order: usize,
    e1: [f64; 3],
    e2: [f64; 3],
    sigma: f64,
}

impl TangentExpansion {
    /// The kernel sum at tangent offset `u` (mesh units, 3-D, in the plane of `e1`, `e2`).
    #[inline]
    pub fn eval(&self, u: [f64; 3]) -> f64 {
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

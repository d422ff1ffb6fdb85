//! The resolvent polynomial: `exp(-t M^-1 L)` as a polynomial in the resolvent
//! `R = (M + tau L)^-1 M` (a "restricted-denominator" rational approximation, Moret and Novati
//! 2004), `exp(-t lambda) ~ p(1 / (1 + tau lambda))`, `p(r) = r q(r)` with `q` of degree
//! `steps - 1`, fitted once per number of solves, and its application with one factorisation.

use crate::sparse::Solver;

/// Gauss-Legendre nodes of the fit's L2 norm: at least this many, and at least
/// [`NODES_PER_DEGREE`] per coefficient (the integrand `exp(-a (1/r - 1)) / r` is smooth on
/// (0, 1], so this resolves it far below the fit's own residual).
const MIN_NODES: usize = 200;
/// See [`MIN_NODES`].
const NODES_PER_DEGREE: usize = 4;

/// The shift `a` is first scanned on a grid of this step...
const SCAN_STEP: f64 = 0.25;
/// ... over `(0, SCAN_STEPS_PER_DEGREE * m * SCAN_STEP]`, ...
const SCAN_STEPS_PER_DEGREE: usize = 8;
/// ... and at least `(0, SCAN_MIN_STEPS * SCAN_STEP]`.
const SCAN_MIN_STEPS: usize = 16;
/// Then golden-section steps around the best grid point: the bracket shrinks to
/// `0.5 * 0.618^40`, about 2e-9.
const GOLDEN_ITERATIONS: usize = 40;

/// Newton's iteration for the Legendre nodes stops after this many steps...
const NEWTON_MAX_STEPS: usize = 100;
/// ... or below this step (about the spacing of doubles near 1).
const NEWTON_TOLERANCE: f64 = 1e-15;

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
pub(crate) fn resolvent_polynomial(m: usize) -> (f64, Vec<f64>) {
    if m <= 1 {
        return (1.0, vec![1.0]);
    }
    let (x, w) = gauss_legendre_01(MIN_NODES.max(NODES_PER_DEGREE * m));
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
    let step = SCAN_STEP;
    let mut best = (f64::INFINITY, 1.0);
    for i in 1..=(SCAN_STEPS_PER_DEGREE * m).max(SCAN_MIN_STEPS) {
        let a = i as f64 * step;
        let e = fit(a).0;
        if e < best.0 {
            best = (e, a);
        }
    }
    // The bracket around the best grid point; `a` stays positive.
    let (mut lo, mut hi) = ((best.1 - step).max(1e-3), best.1 + step);
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..GOLDEN_ITERATIONS {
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
        // Tricomi's initial guess for the i-th root of P_n.
        let mut z = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        for _ in 0..NEWTON_MAX_STEPS {
            let (p, dp) = eval(z);
            let dz = p / dp;
            z -= dz;
            if dz.abs() < NEWTON_TOLERANCE {
                break;
            }
        }
        let (_, dp) = eval(z);
        x.push(0.5 * (1.0 - z));
        w.push(1.0 / ((1.0 - z * z) * dp * dp));
    }
    (x, w)
}

/// Evaluates `p(R) u0 = sum_k c_k P_k(2R - 1) R u0` with `P_k` the Legendre polynomials, by their
/// three-term recurrence (stable: the spectrum of `2R - 1` lies in (-1, 1]). `rhs = M u0`.
/// Uses `coeffs.len()` solves.
pub(crate) fn apply_polynomial(
    solver: &Solver,
    mass: &[f64],
    rhs: Vec<f64>,
    coeffs: &[f64],
) -> Vec<f64> {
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

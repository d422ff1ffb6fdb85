//! Jacobi-preconditioned conjugate gradients (Hestenes and Stiefel 1952): the fallback of
//! [`super::Solver`] when the Cholesky factorisation fails.

use super::LowerCsc;

/// Iteration bound.
const CG_MAX_ITERATIONS: usize = 5000;

/// Relative residual `|r| / |b|` at which the iteration stops.
const CG_TOLERANCE: f64 = 1e-12;

/// Solves `A x = b` in place to a relative residual of [`CG_TOLERANCE`] or
/// [`CG_MAX_ITERATIONS`] (`M + tau L` with tau ~ sigma^2 is well conditioned: a few hundred
/// iterations).
pub(crate) fn solve(a: &LowerCsc, b: &mut [f64]) {
    let n = a.n();
    let inv_diag: Vec<f64> = (0..n).map(|j| 1.0 / a.val[a.col_ptr[j] as usize]).collect();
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
        a.mul(&p, &mut ap);
        let pap: f64 = p.iter().zip(&ap).map(|(p, a)| p * a).sum();
        if pap.is_nan() || pap <= 0.0 {
            break;
        }
        let alpha = rz / pap;
        for i in 0..n {
            x[i] += alpha * p[i];
            r[i] -= alpha * ap[i];
        }
        if r.iter().map(|v| v * v).sum::<f64>().sqrt() <= CG_TOLERANCE * norm_b {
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

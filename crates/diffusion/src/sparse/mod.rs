//! Sparse linear algebra for symmetric positive definite systems, independent of where they
//! come from: a symmetric matrix by its lower triangle ([`LowerCsc`]), a fill-reducing order
//! ([`nested_dissection`]), a supernodal Cholesky factorisation ([`cholesky`]) and its
//! triangular solves ([`triangular_solve`]) that run the independent subtrees of the
//! elimination tree ([`elimination_tree`]) in parallel, and preconditioned conjugate gradients
//! as the fallback ([`cg`]).

pub(crate) mod cg;
pub(crate) mod cholesky;
mod elimination_tree;
pub(crate) mod nested_dissection;
mod triangular_solve;

use cholesky::Cholesky;

/// The lower triangle (diagonal first in each column) of a symmetric matrix in CSC form.
pub(crate) struct LowerCsc {
    pub(crate) col_ptr: Vec<u32>,
    pub(crate) row_idx: Vec<u32>,
    pub(crate) val: Vec<f64>,
}

impl LowerCsc {
    pub(crate) fn n(&self) -> usize {
        self.col_ptr.len() - 1
    }

    /// `y = A x` from the lower triangle.
    pub(crate) fn mul(&self, x: &[f64], y: &mut [f64]) {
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

    /// The residual `max |A x - b|`.
    #[cfg(test)]
    pub(crate) fn residual(&self, x: &[f64], b: &[f64]) -> f64 {
        let mut ax = vec![0.0; self.n()];
        self.mul(x, &mut ax);
        crate::test_support::max_abs_diff(&ax, b)
    }

    /// The matrix's graph as symmetric CSR without the diagonal: the neighbours of `i` are
    /// `adjacency[offsets[i]..offsets[i + 1]]`.
    pub(crate) fn graph(&self) -> (Vec<u32>, Vec<u32>) {
        let n = self.n();
        let mut offsets = vec![0u32; n + 1];
        let off_diagonal = || {
            (0..n).flat_map(move |j| {
                let range = self.col_ptr[j] as usize..self.col_ptr[j + 1] as usize;
                self.row_idx[range]
                    .iter()
                    .filter(move |&&i| i as usize != j)
                    .map(move |&i| (j as u32, i))
            })
        };
        for (j, i) in off_diagonal() {
            offsets[j as usize + 1] += 1;
            offsets[i as usize + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut adjacency = vec![0u32; offsets[n] as usize];
        for (j, i) in off_diagonal() {
            adjacency[fill[j as usize] as usize] = i;
            fill[j as usize] += 1;
            adjacency[fill[i as usize] as usize] = j;
            fill[i as usize] += 1;
        }
        (offsets, adjacency)
    }
}

/// Solves `A x = b` for a symmetric positive definite `A`: one sparse Cholesky factorisation,
/// with preconditioned conjugate gradients as the fallback should the factorisation fail (out
/// of memory, or a matrix that rounding made indefinite).
pub(crate) enum Solver {
    Cholesky(Box<Cholesky>),
    Cg(LowerCsc),
}

impl Solver {
    /// The symbolic analysis of `matrix` in the elimination order `order` (position ->
    /// index), to be factorised by [`Analysed::factorize`].
    pub(crate) fn analyse(matrix: LowerCsc, order: &[u32]) -> Analysed {
        let analysis = cholesky::Analysis::new(&matrix, order);
        Analysed { matrix, analysis }
    }

    pub(crate) fn solve(&self, b: &mut [f64]) {
        match self {
            Solver::Cholesky(c) => c.solve_in_place(b),
            Solver::Cg(m) => cg::solve(m, b),
        }
    }
}

/// A matrix and, unless it failed, its symbolic Cholesky analysis.
pub(crate) struct Analysed {
    matrix: LowerCsc,
    analysis: Option<cholesky::Analysis>,
}

impl Analysed {
    /// The numeric factorisation, or conjugate gradients where it fails.
    pub(crate) fn factorize(self) -> Solver {
        match self.analysis.and_then(|a| a.factorize()) {
            Some(llt) => Solver::Cholesky(Box::new(llt)),
            None => Solver::Cg(self.matrix),
        }
    }
}

//! Supernodal triangular solves `L y = b` and `L^T x = y` over the elimination tree, its
//! disjoint subtrees in parallel (forward: children before parents, backward: parents before
//! children; Liu 1990). The forward solve is written left-looking: each supernode gathers the
//! products `L_d x_d` of the descendants that reach it, in increasing order, which its
//! descendants left in a buffer, so that every entry goes through the same operations in the
//! same order as in faer's sequential supernodal solve (and the same dense kernels), whatever
//! the number of threads.

use std::sync::atomic::{AtomicU64, Ordering};

use faer::linalg::matmul::matmul_with_conj;
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place_with_conj, solve_upper_triangular_in_place_with_conj,
};
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::{Accum, Conj, MatMut, MatRef, Par};

use super::elimination_tree::Tree;

/// Dense kernels on one thread, as in the factorisation.
const DENSE_PAR: Par = Par::Seq;

/// Solves `L L^T x = b` in place, `L` in faer's supernodal layout (`values`) and `b` in the
/// factor's order.
pub(crate) fn solve_in_place(
    sym: &SymbolicSupernodalCholesky<u32>,
    values: &[f64],
    tree: &Tree,
    b: &mut [f64],
) {
    let atomic = |v: f64| AtomicU64::new(v.to_bits());
    let n_products = sym.col_ptr_for_row_idx()[sym.n_supernodes()] as usize;
    let solve = Solve {
        sym,
        values,
        tree,
        x: b.iter().map(|&v| atomic(v)).collect(),
        products: (0..n_products).map(|_| atomic(0.0)).collect(),
    };
    tree.bottom_up(&|supernodes| solve.task(supernodes, Solve::forward));
    tree.top_down(&|supernodes| solve.task(supernodes, Solve::backward));
    for (b, x) in b.iter_mut().zip(&solve.x) {
        *b = load(x);
    }
}

fn load(a: &AtomicU64) -> f64 {
    f64::from_bits(a.load(Ordering::Relaxed))
}

fn store(a: &AtomicU64, v: f64) {
    a.store(v.to_bits(), Ordering::Relaxed);
}

/// What the solve's tasks share: the solution, each entry written by the task of its
/// supernode only, and the forward products `L_d x_d` (one per row of each pattern). A task
/// reads only what tasks finished before it wrote (rayon's joins order them), so relaxed
/// atomics suffice.
struct Solve<'a> {
    sym: &'a SymbolicSupernodalCholesky<u32>,
    values: &'a [f64],
    tree: &'a Tree,
    x: Vec<AtomicU64>,
    products: Vec<AtomicU64>,
}

/// A task's scratch: the current supernode's entries of the solution and a column of the
/// length of its pattern.
#[derive(Default)]
struct Scratch {
    top: Vec<f64>,
    column: Vec<f64>,
}

impl Solve<'_> {
    /// Runs `step` on `supernodes` in order, with one scratch.
    fn task(&self, supernodes: &[u32], step: fn(&Self, usize, &mut Scratch)) {
        let mut scratch = Scratch::default();
        for &s in supernodes {
            step(self, s as usize, &mut scratch);
        }
    }

    /// The columns of `s`, its pattern, its block of `L` (diagonal block above the rows of
    /// the pattern) and where its forward products start.
    fn supernode(&self, s: usize) -> (usize, usize, &[u32], MatRef<'_, f64>, usize) {
        let sym = self.sym;
        let (start, end) = (
            sym.supernode_begin()[s] as usize,
            sym.supernode_end()[s] as usize,
        );
        let pattern = sym.supernode(s).pattern();
        let val = sym.col_ptr_for_val()[s] as usize..sym.col_ptr_for_val()[s + 1] as usize;
        let ncols = end - start;
        let block =
            MatRef::from_column_major_slice(&self.values[val], ncols + pattern.len(), ncols);
        let products = sym.col_ptr_for_row_idx()[s] as usize;
        (start, end, pattern, block, products)
    }

    /// `L_ss y_s = b_s - sum_d L_{d,s} y_d`, then the product `L_{s,pattern} y_s` for the
    /// ancestors.
    fn forward(&self, s: usize, scratch: &mut Scratch) {
        let (start, end, pattern, block, products) = self.supernode(s);
        let Scratch { top, column } = scratch;
        top.clear();
        top.extend(self.x[start..end].iter().map(load));
        for (d, first) in self.tree.descendants(s) {
            let (_, _, d_pattern, _, d_products) = self.supernode(d);
            let rows = d_pattern[first..]
                .iter()
                .take_while(|&&r| (r as usize) < end);
            for (&r, p) in rows.zip(&self.products[d_products + first..]) {
                top[r as usize - start] -= load(p);
            }
        }
        let ncols = end - start;
        let (l_top, l_bottom) = block.split_at_row(ncols);
        let mut y = MatMut::from_column_major_slice_mut(top, ncols, 1);
        solve_lower_triangular_in_place_with_conj(l_top, Conj::No, y.rb_mut(), DENSE_PAR);
        // Grown, not cleared: the product replaces what is there.
        if column.len() < pattern.len() {
            column.resize(pattern.len(), 0.0);
        }
        let column = &mut column[..pattern.len()];
        matmul_with_conj(
            MatMut::from_column_major_slice_mut(column, pattern.len(), 1),
            Accum::Replace,
            l_bottom,
            Conj::No,
            y.rb(),
            Conj::No,
            1.0,
            DENSE_PAR,
        );
        for (x, &v) in self.x[start..end].iter().zip(top.iter()) {
            store(x, v);
        }
        for (p, &v) in self.products[products..].iter().zip(column.iter()) {
            store(p, v);
        }
    }

    /// `L_ss^T x_s = y_s - L_{pattern,s}^T x_pattern`, the pattern's rows being ancestors'.
    fn backward(&self, s: usize, scratch: &mut Scratch) {
        let (start, end, pattern, block, _) = self.supernode(s);
        let Scratch { top, column } = scratch;
        top.clear();
        top.extend(self.x[start..end].iter().map(load));
        column.clear();
        column.extend(pattern.iter().map(|&r| load(&self.x[r as usize])));
        let ncols = end - start;
        let (l_top, l_bottom) = block.split_at_row(ncols);
        let mut x = MatMut::from_column_major_slice_mut(top, ncols, 1);
        matmul_with_conj(
            x.rb_mut(),
            Accum::Add,
            l_bottom.transpose(),
            Conj::Yes,
            MatRef::from_column_major_slice(column, pattern.len(), 1),
            Conj::No,
            -1.0,
            DENSE_PAR,
        );
        solve_upper_triangular_in_place_with_conj(l_top.transpose(), Conj::Yes, x, DENSE_PAR);
        for (x, &v) in self.x[start..end].iter().zip(top.iter()) {
            store(x, v);
        }
    }
}

//! Sparse Cholesky factorisation `P A P^T = L L^T`: faer's symbolic analysis (supernodes and
//! their row patterns), with the numeric factorisation done here by left-looking supernodes
//! (Ng and Peyton 1993) over the supernodal elimination tree ([`super::elimination_tree`]),
//! whose disjoint subtrees are independent and run in parallel (Liu 1990), and the triangular
//! solves over the same tree ([`super::triangular_solve`]). Every supernode is computed by the
//! same operations in the same order whatever the schedule (its descendants' updates in
//! increasing order, dense kernels on one thread), so neither the factor nor a solution
//! depends on the number of threads.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use super::elimination_tree::Tree;
use super::{triangular_solve, LowerCsc};
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::perm::PermRef;
use faer::reborrow::{Reborrow, ReborrowMut};
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, LltRef, SymbolicCholesky,
    SymbolicCholeskyRaw, SymmetricOrdering,
};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::SymbolicSparseColMatRef;
use faer::{Accum, Conj, MatMut, MatRef, Par, Side};

/// Dense kernels run on one thread: the parallelism is over the elimination tree, and faer's
/// parallel kernels round differently with the number of threads.
const DENSE_PAR: Par = Par::Seq;

/// Supernodes of at least this many columns (the top separators of the nested dissection, on
/// the critical path of the tree) compute their descendants' updates in parallel.
const WIDE_COLUMNS: usize = 256;
/// The products of those updates are computed in batches of at most this many entries (or
/// one product).
const BATCH_ENTRIES: usize = 1 << 22;
/// ... and subtracted in parallel over chunks of this many columns.
const SCATTER_COLUMNS: usize = 32;

/// A numeric sparse `L L^T` factor in faer's supernodal layout, and its symbolic structure.
pub(crate) struct Cholesky {
    symbolic: SymbolicCholesky<u32>,
    values: Vec<f64>,
    tree: Tree,
}

/// The symbolic factorisation of a matrix in a given order, its supernodal elimination tree
/// (`None` for a simplicial analysis, which is not factorised here) and the matrix in that
/// order.
pub(crate) struct Analysis {
    symbolic: SymbolicCholesky<u32>,
    tree: Option<Tree>,
    permuted: LowerCsc,
}

impl Analysis {
    /// The analysis of `matrix` with the elimination order `order` (position -> index); `None`
    /// when the order is not a permutation or memory runs out.
    pub(crate) fn new(matrix: &LowerCsc, order: &[u32]) -> Option<Self> {
        let n = matrix.n();
        let inverse = inverse_permutation(order, n)?;
        let pattern =
            SymbolicSparseColMatRef::new_checked(n, n, &matrix.col_ptr, None, &matrix.row_idx);
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        // faer's analysis is sequential: the matrix is permuted beside it, and the elimination
        // tree built as soon as it is done.
        let (analysed, permuted) = rayon::join(
            || {
                let symbolic = factorize_symbolic_cholesky(
                    pattern,
                    Side::Lower,
                    SymmetricOrdering::Custom(PermRef::new_checked(order, &inverse, n)),
                    params,
                )
                .ok()?;
                let tree = match symbolic.raw() {
                    SymbolicCholeskyRaw::Supernodal(supernodal) => Some(Tree::of(supernodal)),
                    SymbolicCholeskyRaw::Simplicial(_) => None,
                };
                Some((symbolic, tree))
            },
            || permuted_lower(matrix, &inverse),
        );
        let (symbolic, tree) = analysed?;
        Some(Analysis {
            symbolic,
            permuted,
            tree,
        })
    }

    /// The numeric factorisation; `None` on a non-positive pivot or when memory runs out.
    pub(crate) fn factorize(self) -> Option<Cholesky> {
        self.factorize_with(WIDE_COLUMNS)
    }

    /// [`Analysis::factorize`] with the supernodes of at least `wide` columns updated in
    /// parallel.
    fn factorize_with(self, wide: usize) -> Option<Cholesky> {
        let (SymbolicCholeskyRaw::Supernodal(supernodal), Some(tree)) =
            (self.symbolic.raw(), self.tree)
        else {
            return None;
        };
        let values = factorize_numeric(supernodal, &self.permuted, &tree, wide)?;
        Some(Cholesky {
            symbolic: self.symbolic,
            values,
            tree,
        })
    }
}

impl Cholesky {
    /// Factorises `matrix` with the elimination order `order` (position -> index).
    #[cfg(test)]
    pub(crate) fn factorize(matrix: &LowerCsc, order: &[u32]) -> Option<Self> {
        Analysis::new(matrix, order)?.factorize()
    }

    /// Solves `A x = b` in place (`b` of length n) by the supernodal triangular solves of
    /// [`triangular_solve`], over the elimination tree in parallel.
    pub(crate) fn solve_in_place(&self, b: &mut [f64]) {
        let SymbolicCholeskyRaw::Supernodal(sym) = self.symbolic.raw() else {
            // Not made by `Analysis::factorize`, which keeps supernodal analyses only.
            return self.faer_solve_in_place(b);
        };
        let Some(perm) = self.symbolic.perm() else {
            return triangular_solve::solve_in_place(sym, &self.values, &self.tree, b);
        };
        let (forward, inverse) = perm.arrays();
        let mut x: Vec<f64> = forward.iter().map(|&i| b[i as usize]).collect();
        triangular_solve::solve_in_place(sym, &self.values, &self.tree, &mut x);
        for (b, &i) in b.iter_mut().zip(inverse) {
            *b = x[i as usize];
        }
    }

    /// faer's sequential solve with the same factor: the reference for
    /// [`Cholesky::solve_in_place`].
    fn faer_solve_in_place(&self, b: &mut [f64]) {
        let n = b.len();
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(1, DENSE_PAR));
        LltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(b, n, 1),
            DENSE_PAR,
            MemStack::new(&mut mem),
        );
    }
}

/// The inverse of `order` when it is a permutation of `0..n`.
fn inverse_permutation(order: &[u32], n: usize) -> Option<Vec<u32>> {
    let mut inverse = vec![u32::MAX; n];
    for (i, &v) in order.iter().enumerate() {
        let slot = inverse.get_mut(v as usize)?;
        if *slot != u32::MAX {
            return None;
        }
        *slot = i as u32;
    }
    (order.len() == n).then_some(inverse)
}

/// The lower triangle of `P A P^T` (`inverse[i]` the new index of `i`), rows unsorted.
fn permuted_lower(a: &LowerCsc, inverse: &[u32]) -> LowerCsc {
    let n = a.n();
    let entries = || {
        (0..n).flat_map(move |j| {
            let range = a.col_ptr[j] as usize..a.col_ptr[j + 1] as usize;
            a.row_idx[range.clone()]
                .iter()
                .zip(&a.val[range])
                .map(move |(&i, &v)| {
                    let (pi, pj) = (inverse[i as usize], inverse[j]);
                    (pi.min(pj), pi.max(pj), v)
                })
        })
    };
    let mut col_ptr = vec![0u32; n + 1];
    for (col, _, _) in entries() {
        col_ptr[col as usize + 1] += 1;
    }
    for j in 0..n {
        col_ptr[j + 1] += col_ptr[j];
    }
    let nnz = col_ptr[n] as usize;
    let mut next = col_ptr.clone();
    let (mut row_idx, mut val) = (vec![0u32; nnz], vec![0.0; nnz]);
    for (col, row, v) in entries() {
        let slot = &mut next[col as usize];
        row_idx[*slot as usize] = row;
        val[*slot as usize] = v;
        *slot += 1;
    }
    LowerCsc {
        col_ptr,
        row_idx,
        val,
    }
}

/// What the numeric factorisation shares between its tasks: each supernode's block of the
/// factor (column-major, its columns' rows then its pattern's), written by its own task and
/// read, once written, by its ancestors'.
struct Factorisation<'a> {
    sym: &'a SymbolicSupernodalCholesky<u32>,
    a: &'a LowerCsc,
    tree: &'a Tree,
    blocks: Vec<Mutex<&'a mut [f64]>>,
    failed: AtomicBool,
    /// Scratch of tasks that have finished, for the next ones.
    pool: Mutex<Vec<Scratch>>,
    /// The most columns of a supernode.
    widest: usize,
    /// Supernodes of at least this many columns take [`Factorisation::wide_updates`].
    wide: usize,
}

/// A descendant's update of [`Factorisation::product`]: the rows, how many of them are the
/// supernode's columns, and the values.
type Product<'p> = (&'p [u32], usize, Vec<f64>);

/// Per-task scratch: row positions within the current supernode, the update buffer and the
/// dense Cholesky's workspace.
struct Scratch {
    local: Vec<u32>,
    update: Vec<f64>,
    dense: MemBuffer,
}

/// The numeric factor in faer's supernodal layout, or `None` on a non-positive pivot or when
/// memory runs out.
fn factorize_numeric(
    sym: &SymbolicSupernodalCholesky<u32>,
    a: &LowerCsc,
    tree: &Tree,
    wide: usize,
) -> Option<Vec<f64>> {
    let ns = sym.n_supernodes();
    // Fail (and fall back to conjugate gradients) rather than abort when the factor does not
    // fit; then take zeroed memory from the allocator, whose pages the tasks that write a
    // block touch first, in parallel.
    Vec::<f64>::new().try_reserve_exact(sym.len_val()).ok()?;
    let mut values = vec![0.0f64; sym.len_val()];
    let mut blocks = Vec::with_capacity(ns);
    let mut rest = values.as_mut_slice();
    for s in 0..ns {
        let len = (sym.col_ptr_for_val()[s + 1] - sym.col_ptr_for_val()[s]) as usize;
        let (block, tail) = rest.split_at_mut(len);
        blocks.push(Mutex::new(block));
        rest = tail;
    }
    let widest = (0..ns)
        .map(|s| (sym.supernode_end()[s] - sym.supernode_begin()[s]) as usize)
        .max()
        .unwrap_or(0);
    let run = Factorisation {
        sym,
        a,
        tree,
        blocks,
        failed: AtomicBool::new(false),
        pool: Mutex::new(Vec::new()),
        widest,
        wide,
    };
    run.tree.bottom_up(&|supernodes| {
        run.with_scratch(|scratch| {
            for &s in supernodes {
                run.supernode(s as usize, scratch);
            }
        })
    });
    let failed = run.failed.load(Ordering::Relaxed);
    drop(run);
    (!failed).then_some(values)
}

impl Factorisation<'_> {
    /// Runs `f` with a scratch from the pool (or a new one), then returns it there.
    fn with_scratch(&self, f: impl FnOnce(&mut Scratch)) {
        let pooled = self.pool.lock().ok().and_then(|mut p| p.pop());
        let scratch = pooled.or_else(|| {
            let req = cholesky_in_place_scratch::<f64>(self.widest, DENSE_PAR, Default::default());
            Some(Scratch {
                local: vec![0; self.sym.nrows()],
                update: Vec::new(),
                dense: MemBuffer::try_new(req).ok()?,
            })
        });
        let Some(mut scratch) = scratch else {
            self.failed.store(true, Ordering::Relaxed);
            return;
        };
        f(&mut scratch);
        if let Ok(mut p) = self.pool.lock() {
            p.push(scratch);
        }
    }

    /// Descendant `d`'s update `L_d L_d^T` to the supernode with columns `s_start..s_end`,
    /// `first` the position in `d`'s pattern of its first row there, into `out`: the rows of
    /// the pattern from there on and how many of them are columns of the supernode; `None`
    /// when `d`'s block cannot be read.
    fn product<'p>(
        &'p self,
        (d, first): (usize, usize),
        s_end: usize,
        out: &mut Vec<f64>,
    ) -> Option<(&'p [u32], usize)> {
        let sym = self.sym;
        let ld = self.blocks[d].lock().ok()?;
        let d_pattern = sym.supernode(d).pattern();
        let d_ncols = (sym.supernode_end()[d] - sym.supernode_begin()[d]) as usize;
        let d_nrows = d_ncols + d_pattern.len();
        let mid = d_pattern[first..].partition_point(|&r| (r as usize) < s_end);
        let rows = &d_pattern[first..];
        let m = rows.len();
        let ld = MatRef::from_column_major_slice(&ld[..], d_nrows, d_ncols);
        let below = ld.subrows(d_ncols + first, m);
        let across = ld.subrows(d_ncols + first, mid);
        // Grown, not cleared: the product replaces what is there.
        if out.len() < m * mid {
            out.resize(m * mid, 0.0);
        }
        matmul(
            MatMut::from_column_major_slice_mut(&mut out[..m * mid], m, mid),
            Accum::Replace,
            below,
            across.transpose(),
            1.0,
            DENSE_PAR,
        );
        Some((rows, mid))
    }

    /// Subtracts an update of [`Factorisation::product`] (`rows`, `mid`, `upd`) from the
    /// columns `c0..c0 + part.len() / s_nrows` of the supernode with columns from `s_start`
    /// and `s_nrows` rows, held in `part` (`local`: its pattern's rows' positions).
    fn scatter(
        (rows, mid, upd): (&[u32], usize, &[f64]),
        part: &mut [f64],
        (c0, s_start, s_nrows): (usize, usize, usize),
        local: &[u32],
    ) {
        let m = rows.len();
        let c1 = c0 + part.len() / s_nrows;
        let j0 = rows[..mid].partition_point(|&r| (r as usize) < c0);
        let j1 = rows[..mid].partition_point(|&r| (r as usize) < c1);
        for (j, &cj) in rows.iter().enumerate().take(j1).skip(j0) {
            let col = &mut part[(cj as usize - c0) * s_nrows..][..s_nrows];
            let upd = &upd[j * m..][..m];
            for (i, &ri) in rows.iter().enumerate().skip(j) {
                let row = if i < mid {
                    ri as usize - s_start
                } else {
                    local[ri as usize] as usize
                };
                col[row] -= upd[i];
            }
        }
    }

    /// The updates of the descendants of a wide supernode (block `ls`): their products in
    /// parallel, in batches, each subtracted column by column in increasing order of the
    /// descendants, the columns in parallel. Every entry goes through the same operations in
    /// the same order as in the sequential loop; false when a block cannot be read.
    fn wide_updates(
        &self,
        s: usize,
        (s_start, s_end, s_nrows): (usize, usize, usize),
        ls: &mut [f64],
        local: &[u32],
    ) -> bool {
        let pairs: Vec<(usize, usize)> = self.tree.descendants(s).collect();
        let mut rest = &pairs[..];
        while !rest.is_empty() {
            let mut entries = 0;
            let len = rest
                .iter()
                .take_while(|&&(d, first)| {
                    let rows = &self.sym.supernode(d).pattern()[first..];
                    let mid = rows.partition_point(|&r| (r as usize) < s_end);
                    entries += rows.len() * mid;
                    entries <= BATCH_ENTRIES
                })
                .count()
                .max(1);
            let (batch, tail) = rest.split_at(len);
            rest = tail;
            let products: Option<Vec<Product>> = batch
                .par_iter()
                .map(|&pair| {
                    let mut out = Vec::new();
                    let (rows, mid) = self.product(pair, s_end, &mut out)?;
                    Some((rows, mid, out))
                })
                .collect();
            let Some(products) = products else {
                return false;
            };
            ls.par_chunks_mut(s_nrows * SCATTER_COLUMNS)
                .enumerate()
                .for_each(|(c, part)| {
                    let c0 = s_start + c * SCATTER_COLUMNS;
                    for (rows, mid, upd) in &products {
                        Self::scatter((rows, *mid, upd), part, (c0, s_start, s_nrows), local);
                    }
                });
        }
        true
    }

    /// Factorises supernode `s` once its descendants are: its columns of `A`, less the
    /// updates `L_d L_d^T` of the descendants that reach them, then the dense Cholesky of its
    /// diagonal block and the triangular solve of the rows below.
    fn supernode(&self, s: usize, scratch: &mut Scratch) {
        if self.failed.load(Ordering::Relaxed) {
            return;
        }
        let sym = self.sym;
        let (s_start, s_end) = (
            sym.supernode_begin()[s] as usize,
            sym.supernode_end()[s] as usize,
        );
        let s_pattern = sym.supernode(s).pattern();
        let s_ncols = s_end - s_start;
        let s_nrows = s_ncols + s_pattern.len();
        for (i, &r) in s_pattern.iter().enumerate() {
            scratch.local[r as usize] = (s_ncols + i) as u32;
        }
        let Ok(mut guard) = self.blocks[s].lock() else {
            self.failed.store(true, Ordering::Relaxed);
            return;
        };
        let ls: &mut [f64] = &mut guard;
        // === A's columns (written first, not read: a read would map the allocator's zero
        // page, and the write then fault a second time)
        ls.fill(0.0);
        for j in s_start..s_end {
            let range = self.a.col_ptr[j] as usize..self.a.col_ptr[j + 1] as usize;
            for (&i, &v) in self.a.row_idx[range.clone()].iter().zip(&self.a.val[range]) {
                let i = i as usize;
                let row = if i < s_end {
                    i - s_start
                } else {
                    scratch.local[i] as usize
                };
                ls[(j - s_start) * s_nrows + row] += v;
            }
        }
        // === Updates from the descendants, in increasing order
        let shape = (s_start, s_end, s_nrows);
        let updated = if s_ncols >= self.wide {
            self.wide_updates(s, shape, ls, &scratch.local)
        } else {
            self.tree.descendants(s).all(|pair| {
                let Some((rows, mid)) = self.product(pair, s_end, &mut scratch.update) else {
                    return false;
                };
                let upd = (rows, mid, &scratch.update[..]);
                Self::scatter(upd, ls, (s_start, s_start, s_nrows), &scratch.local);
                true
            })
        };
        if !updated {
            self.failed.store(true, Ordering::Relaxed);
            return;
        }
        // === Dense factorisation of the supernode
        let block = MatMut::from_column_major_slice_mut(ls, s_nrows, s_ncols);
        let (mut top, bottom) = block.split_at_row_mut(s_ncols);
        let ok = cholesky_in_place(
            top.rb_mut(),
            Default::default(),
            DENSE_PAR,
            MemStack::new(&mut scratch.dense),
            Default::default(),
        )
        .is_ok();
        if !ok {
            self.failed.store(true, Ordering::Relaxed);
            return;
        }
        solve_lower_triangular_in_place(top.rb(), bottom.transpose_mut(), DENSE_PAR);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse::nested_dissection::nested_dissection;
    use crate::test_support::max_abs_diff;
    use faer::sparse::SparseColMatRef;

    /// `I + tau K` with `K` the 5-point Laplacian of a `k x k` grid (lower CSC), and the grid's
    /// points.
    fn grid(k: usize, tau: f64) -> (LowerCsc, Vec<glam::Vec3>) {
        let n = k * k;
        let (mut col_ptr, mut row_idx, mut val) = (vec![0u32], Vec::new(), Vec::new());
        for j in 0..n {
            let (x, y) = (j % k, j / k);
            let degree = [x > 0, x + 1 < k, y > 0, y + 1 < k]
                .iter()
                .filter(|&&b| b)
                .count();
            row_idx.push(j as u32);
            val.push(1.0 + tau * degree as f64);
            for (ok, i) in [(x + 1 < k, j + 1), (y + 1 < k, j + k)] {
                if ok {
                    row_idx.push(i as u32);
                    val.push(-tau);
                }
            }
            col_ptr.push(row_idx.len() as u32);
        }
        let points = (0..n)
            .map(|j| glam::Vec3::new((j % k) as f32, (j / k) as f32, 0.0))
            .collect();
        (
            LowerCsc {
                col_ptr,
                row_idx,
                val,
            },
            points,
        )
    }

    fn order(a: &LowerCsc, points: &[glam::Vec3]) -> Vec<u32> {
        let (offsets, adjacency) = a.graph();
        nested_dissection(&offsets, &adjacency, points)
    }

    /// faer's own numeric factorisation and solve on the same symbolic structure: the
    /// independent reference.
    fn faer_solve(a: &LowerCsc, order: &[u32], b: &mut [f64]) {
        let Some(analysis) = Analysis::new(a, order) else {
            panic!("no analysis");
        };
        let n = a.n();
        let sym = &analysis.symbolic;
        let pattern = SymbolicSparseColMatRef::new_checked(n, n, &a.col_ptr, None, &a.row_idx);
        let mut values = vec![0.0; sym.len_val()];
        let mut mem =
            MemBuffer::new(sym.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()));
        let Ok(llt) = sym.factorize_numeric_llt(
            &mut values,
            SparseColMatRef::new(pattern, &a.val),
            Side::Lower,
            Default::default(),
            Par::Seq,
            MemStack::new(&mut mem),
            Default::default(),
        ) else {
            panic!("faer did not factorise");
        };
        let mut mem = MemBuffer::new(sym.solve_in_place_scratch::<f64>(1, Par::Seq));
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(b, n, 1),
            Par::Seq,
            MemStack::new(&mut mem),
        );
    }

    #[test]
    fn cholesky_matches_faer_and_does_not_depend_on_the_thread_count() {
        let (a, points) = grid(150, 0.7);
        let order = order(&a, &points);
        let b: Vec<f64> = (0..a.n())
            .map(|i| ((i * 7919) % 1000) as f64 / 1000.0)
            .collect();
        let run = |threads: usize| {
            let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
                panic!("no thread pool");
            };
            pool.install(|| {
                let Some(llt) = Cholesky::factorize(&a, &order) else {
                    panic!("the SPD matrix did not factorise");
                };
                let mut x = b.clone();
                llt.solve_in_place(&mut x);
                (llt.values, x)
            })
        };
        let (values, x) = run(1);
        for threads in [2, 3] {
            let (v, y) = run(threads);
            assert!(v == values && y == x, "{threads} threads differ");
        }
        let mut reference = b.clone();
        faer_solve(&a, &order, &mut reference);
        let scale = reference.iter().map(|v| v.abs()).fold(0.0, f64::max);
        let err = max_abs_diff(&x, &reference);
        assert!(err <= 1e-13 * scale, "{err} of {scale}");
        let res = a.residual(&x, &b);
        assert!(res < 1e-12, "residual {res}");
    }

    /// The block-diagonal matrix of `a` and `b` (two components), the points of `b` moved
    /// aside by `offset`.
    fn block_diagonal(
        (a, pa): (LowerCsc, Vec<glam::Vec3>),
        (b, pb): (LowerCsc, Vec<glam::Vec3>),
        offset: glam::Vec3,
    ) -> (LowerCsc, Vec<glam::Vec3>) {
        let (na, nnz) = (a.n() as u32, a.row_idx.len() as u32);
        let mut m = a;
        m.col_ptr.extend(b.col_ptr[1..].iter().map(|&p| p + nnz));
        m.row_idx.extend(b.row_idx.iter().map(|&i| i + na));
        m.val.extend(b.val);
        let points = pa.into_iter().chain(pb.into_iter().map(|p| p + offset));
        (m, points.collect())
    }

    #[test]
    fn tree_parallel_solve_matches_faers_sequential_solve_bit_for_bit() {
        // Two components (a forest of two trees), one large enough for parallel branches.
        let (a, points) = block_diagonal(grid(120, 0.9), grid(37, 0.3), glam::Vec3::X * 500.0);
        let order = order(&a, &points);
        let b: Vec<f64> = (0..a.n())
            .map(|i| ((i * 104_729) % 997) as f64 - 498.0)
            .collect();
        for threads in [1, 2, 3] {
            let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
                panic!("no thread pool");
            };
            let (x, reference) = pool.install(|| {
                let Some(llt) = Cholesky::factorize(&a, &order) else {
                    panic!("the SPD matrix did not factorise");
                };
                let (mut x, mut reference) = (b.clone(), b.clone());
                llt.solve_in_place(&mut x);
                llt.faer_solve_in_place(&mut reference);
                (x, reference)
            });
            let same = x
                .iter()
                .zip(&reference)
                .all(|(u, v)| u.to_bits() == v.to_bits());
            assert!(same, "{threads} threads: {}", max_abs_diff(&x, &reference));
            let res = a.residual(&x, &b);
            assert!(res < 1e-9, "residual {res}");
        }
    }

    #[test]
    fn parallel_updates_of_wide_supernodes_give_the_sequential_factor() {
        let (a, points) = grid(90, 0.6);
        let order = order(&a, &points);
        let factor = |wide: usize, threads: usize| {
            let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
                panic!("no thread pool");
            };
            pool.install(|| {
                let analysis = Analysis::new(&a, &order).and_then(|an| an.factorize_with(wide));
                let Some(llt) = analysis else {
                    panic!("the SPD matrix did not factorise");
                };
                llt.values
            })
        };
        let sequential = factor(usize::MAX, 1);
        for threads in [1, 2, 3] {
            // Every supernode wide, and only the top separators.
            for wide in [1, 40] {
                let values = factor(wide, threads);
                let same = values
                    .iter()
                    .zip(&sequential)
                    .all(|(u, v)| u.to_bits() == v.to_bits());
                assert!(same, "wide {wide}, {threads} threads");
            }
        }
    }

    #[test]
    fn cholesky_refuses_indefinite_matrices_and_bad_orders() {
        let (mut a, points) = grid(40, 0.5);
        let order = order(&a, &points);
        let mut twice = order.clone();
        twice[1] = twice[0];
        assert!(Cholesky::factorize(&a, &twice).is_none());
        assert!(Cholesky::factorize(&a, &order[1..]).is_none());
        // A negative diagonal entry: not positive definite.
        let j = 40 * 20 + 20;
        a.val[a.col_ptr[j] as usize] = -1.0;
        assert!(Cholesky::factorize(&a, &order).is_none());
    }
}

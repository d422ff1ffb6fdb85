//! The supernodal elimination tree of a Cholesky factor (Liu 1990): a supernode's parent is the
//! supernode of the first row of its pattern, and disjoint subtrees are independent in the
//! factorisation and in both triangular solves. [`Tree::bottom_up`] and [`Tree::top_down`]
//! cut the tree into tasks in a way that depends on the tree alone, never on the number of
//! threads, so that what each supernode computes does not either.

use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use rayon::prelude::*;

/// Subtrees of less work than this (in multiply-adds, see [`Tree::work`]) are one task, in
/// increasing supernode order (decreasing top-down).
const TASK_MIN_WORK: f64 = 4e6;

/// The supernodal elimination tree and what each supernode's factorisation reads.
pub(crate) struct Tree {
    /// Children of each supernode (CSR), and the roots.
    child_ptr: Vec<usize>,
    children: Vec<u32>,
    roots: Vec<u32>,
    /// The descendants whose rows reach each supernode's columns (CSR), increasing, and for
    /// each the position in its pattern of its first row in those columns.
    desc_ptr: Vec<usize>,
    descendants: Vec<u32>,
    first_row: Vec<u32>,
    /// Multiply-adds of each subtree's factorisation, about `cols * rows^2` per supernode.
    work: Vec<f64>,
    /// The lowest supernode of each subtree and the subtree's size: its members are
    /// `lowest..=root` when the tree is postordered (as faer's analysis leaves it).
    lowest: Vec<u32>,
    size: Vec<u32>,
}

impl Tree {
    pub(crate) fn of(sym: &SymbolicSupernodalCholesky<u32>) -> Self {
        let ns = sym.n_supernodes();
        let n = sym.nrows();
        let mut supernode_of = vec![0u32; n];
        for s in 0..ns {
            let (b, e) = (
                sym.supernode_begin()[s] as usize,
                sym.supernode_end()[s] as usize,
            );
            supernode_of[b..e].fill(s as u32);
        }
        // (ancestor, descendant) pairs, one per ancestor whose columns a pattern reaches.
        let mut desc_ptr = vec![0usize; ns + 1];
        let mut parent = vec![u32::MAX; ns];
        let mut work = vec![0.0; ns];
        let supernode_of = &supernode_of;
        let reached = |d: usize| {
            let pattern = sym.supernode(d).pattern();
            let mut last = u32::MAX;
            pattern.iter().enumerate().filter_map(move |(i, &r)| {
                let s = supernode_of[r as usize];
                (s != last).then(|| {
                    last = s;
                    (i as u32, s)
                })
            })
        };
        for d in 0..ns {
            for (_, s) in reached(d) {
                desc_ptr[s as usize + 1] += 1;
            }
            parent[d] = sym
                .supernode(d)
                .pattern()
                .first()
                .map_or(u32::MAX, |&r| supernode_of[r as usize]);
            let cols = (sym.supernode_end()[d] - sym.supernode_begin()[d]) as f64;
            let rows = cols + sym.supernode(d).pattern().len() as f64;
            work[d] += cols * rows * rows;
        }
        for s in 0..ns {
            desc_ptr[s + 1] += desc_ptr[s];
        }
        let mut next = desc_ptr.clone();
        let mut descendants = vec![0u32; desc_ptr[ns]];
        let mut first_row = vec![0u32; desc_ptr[ns]];
        for d in 0..ns {
            for (i, s) in reached(d) {
                descendants[next[s as usize]] = d as u32;
                first_row[next[s as usize]] = i;
                next[s as usize] += 1;
            }
        }
        // Children (parents come after their children), subtree work and extent.
        let mut child_ptr = vec![0usize; ns + 1];
        let mut roots = Vec::new();
        let mut lowest: Vec<u32> = (0..ns as u32).collect();
        let mut size = vec![1u32; ns];
        for (s, &p) in parent.iter().enumerate() {
            if p == u32::MAX {
                roots.push(s as u32);
            } else {
                let p = p as usize;
                child_ptr[p + 1] += 1;
                work[p] += work[s];
                lowest[p] = lowest[p].min(lowest[s]);
                size[p] += size[s];
            }
        }
        for s in 0..ns {
            child_ptr[s + 1] += child_ptr[s];
        }
        let mut next = child_ptr.clone();
        let mut children = vec![0u32; child_ptr[ns]];
        for (s, &p) in parent.iter().enumerate() {
            if p != u32::MAX {
                children[next[p as usize]] = s as u32;
                next[p as usize] += 1;
            }
        }
        Tree {
            child_ptr,
            children,
            roots,
            desc_ptr,
            descendants,
            first_row,
            work,
            lowest,
            size,
        }
    }

    /// Runs `task` on every supernode of the forest, children before parents: each call gets
    /// the supernodes of one task in the order they are to be processed, and calls on disjoint
    /// subtrees run in parallel.
    pub(crate) fn bottom_up(&self, task: &(impl Fn(&[u32]) + Sync)) {
        self.forest(&self.roots, &|r| self.bottom_up_from(r, task));
    }

    /// [`Tree::bottom_up`] from `root`.
    fn bottom_up_from(&self, root: u32, task: &(impl Fn(&[u32]) + Sync)) {
        let (mut chain, last) = self.chain(root);
        if self.work[root as usize] < TASK_MIN_WORK {
            task(&self.members(root));
            return;
        }
        self.forest(self.children(last), &|r| self.bottom_up_from(r, task));
        chain.reverse();
        task(&chain);
    }

    /// Runs `task` on every supernode of the forest, parents before children, in the tasks of
    /// [`Tree::bottom_up`] with each task's order reversed.
    pub(crate) fn top_down(&self, task: &(impl Fn(&[u32]) + Sync)) {
        self.forest(&self.roots, &|r| self.top_down_from(r, task));
    }

    /// [`Tree::top_down`] from `root`.
    fn top_down_from(&self, root: u32, task: &(impl Fn(&[u32]) + Sync)) {
        let (chain, last) = self.chain(root);
        if self.work[root as usize] < TASK_MIN_WORK {
            let mut members = self.members(root);
            members.reverse();
            task(&members);
            return;
        }
        task(&chain);
        self.forest(self.children(last), &|r| self.top_down_from(r, task));
    }

    /// Runs `visit` on each of `roots`, in parallel.
    fn forest(&self, roots: &[u32], visit: &(impl Fn(u32) + Sync)) {
        roots.par_iter().with_max_len(1).for_each(|&r| visit(r));
    }

    /// The chain of single children from `root` down, and its last supernode (the first
    /// with no child or several).
    fn chain(&self, root: u32) -> (Vec<u32>, u32) {
        let mut chain = vec![root];
        let mut last = root;
        while let [only] = self.children(last) {
            chain.push(*only);
            last = *only;
        }
        (chain, last)
    }

    /// The subtree under `root`, in increasing order (children before parents).
    fn members(&self, root: u32) -> Vec<u32> {
        let (lowest, size) = (self.lowest[root as usize], self.size[root as usize]);
        if root - lowest + 1 == size {
            return (lowest..=root).collect();
        }
        let mut members = Vec::new();
        let mut stack = vec![root];
        while let Some(s) = stack.pop() {
            members.push(s);
            stack.extend_from_slice(self.children(s));
        }
        members.sort_unstable();
        members
    }

    fn children(&self, s: u32) -> &[u32] {
        &self.children[self.child_ptr[s as usize]..self.child_ptr[s as usize + 1]]
    }

    /// The descendants whose rows reach the columns of `s`, increasing, each with the
    /// position in its pattern of its first row there.
    pub(crate) fn descendants(&self, s: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let range = self.desc_ptr[s]..self.desc_ptr[s + 1];
        self.descendants[range.clone()]
            .iter()
            .zip(&self.first_row[range])
            .map(|(&d, &i)| (d as usize, i as usize))
    }
}

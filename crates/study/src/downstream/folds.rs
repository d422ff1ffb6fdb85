//! k-fold cross-validation over meshes: no mesh is in both the training and the test set of a
//! fold, and every pipeline and model uses the same folds, so their differences are paired.

use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

/// The study's stream of the fold shuffle ([`crate::stream`]).
const FOLD_STREAM: u64 = 0xf01d;

/// Which fold holds out each mesh: `folds.json` in the study's output and beside the dataset's
/// `index.json`, so that other tools train on the same splits.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Folds {
    pub folds: usize,
    pub seed: u64,
    /// `(item, fold)` in the dataset's order.
    pub items: Vec<(String, usize)>,
}

impl Folds {
    /// Deals the items, shuffled by `seed`, round-robin into `folds` folds (sizes differ by at
    /// most one). The order depends on the names only, not on the dataset's order.
    pub fn assign(names: &[String], folds: usize, seed: u64) -> Folds {
        let mut order: Vec<usize> = (0..names.len()).collect();
        order.sort_by(|&a, &b| names[a].cmp(&names[b]));
        order.shuffle(&mut crate::stream(seed, FOLD_STREAM, 0));
        let mut fold = vec![0; names.len()];
        for (k, &i) in order.iter().enumerate() {
            fold[i] = k % folds.max(1);
        }
        Folds {
            folds,
            seed,
            items: names.iter().cloned().zip(fold).collect(),
        }
    }

    /// The fold of item `i`.
    pub fn of(&self, i: usize) -> usize {
        self.items[i].1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folds_partition_the_meshes_evenly_and_depend_on_names_only() {
        let names: Vec<String> = (0..10).map(|i| format!("m{i}")).collect();
        let f = Folds::assign(&names, 4, 3);
        let mut sizes = [0; 4];
        for (_, k) in &f.items {
            sizes[*k] += 1;
        }
        assert_eq!(sizes.iter().sum::<usize>(), 10);
        assert!(sizes.iter().all(|&s| s == 2 || s == 3), "{sizes:?}");
        let mut reversed = names.clone();
        reversed.reverse();
        let g = Folds::assign(&reversed, 4, 3);
        for (name, k) in &f.items {
            assert!(g.items.contains(&(name.clone(), *k)));
        }
        assert_ne!(Folds::assign(&names, 4, 4).items, f.items);
    }
}

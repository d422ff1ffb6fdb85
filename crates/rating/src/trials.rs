//! Each rater's trials: an order and, per trial, which side method A is shown on, both drawn
//! from a seeded RNG (meshgaze-core's [`shuffle_rng`], PCG64) whose seed comes from the
//! config's seed and the rater's id, so a rater who comes back gets the same sequence and the
//! sides are balanced only by chance, as in a double-stimulus design with randomized
//! presentation (ITU-R BT.500).

use meshgaze_core::hash::content_hash;
use meshgaze_core::seed::shuffle_rng;
use rand::seq::SliceRandom;
use rand::Rng;

/// The longest rater id accepted.
pub const MAX_RATER_ID: usize = 64;

/// One presentation: the trial (an index into the config's trial ids) and A's side.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Presentation {
    pub trial: usize,
    pub a_left: bool,
}

/// The rater's seed: the content hash (FNV-1a, 64 bit) of the id, mixed with the study's
/// seed. Stored per rater in the database, so its values must not change.
pub fn rater_seed(study_seed: u64, rater: &str) -> u64 {
    content_hash(rater.as_bytes()) ^ study_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
}

/// The `n` trials in the rater's order, each with A's side.
pub fn presentations(seed: u64, n: usize) -> Vec<Presentation> {
    let mut rng = shuffle_rng(seed);
    let mut order: Vec<usize> = (0..n).collect();
    order.shuffle(&mut rng);
    let sides: Vec<bool> = (0..n).map(|_| rng.random_bool(0.5)).collect();
    order
        .into_iter()
        .map(|trial| Presentation {
            trial,
            a_left: sides[trial],
        })
        .collect()
}

/// Rater ids are 1 to 64 letters, digits, `-`, `_` or `.`: they travel in a cookie and in the
/// database, and are compared byte for byte.
pub fn check_rater_id(id: &str) -> Result<(), String> {
    if id.is_empty() || id.len() > MAX_RATER_ID {
        return Err(format!("a rater id is 1 to {MAX_RATER_ID} characters"));
    }
    if !id
        .bytes()
        .all(|b| b.is_ascii_alphanumeric() || b"-_.".contains(&b))
    {
        return Err("a rater id may hold only letters, digits, '-', '_' and '.'".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_rater_gets_a_permutation_that_is_stable_and_differs_between_raters() {
        let n = 40;
        let a = presentations(rater_seed(1, "alice"), n);
        assert_eq!(a, presentations(rater_seed(1, "alice"), n));
        let mut seen: Vec<usize> = a.iter().map(|p| p.trial).collect();
        seen.sort_unstable();
        assert_eq!(seen, (0..n).collect::<Vec<_>>());
        let b = presentations(rater_seed(1, "bob"), n);
        assert_ne!(a, b);
        assert_ne!(a, presentations(rater_seed(2, "alice"), n));
        assert!(a.iter().any(|p| p.trial != a[0].trial));
    }

    /// The seeds and the first presentations as the hand-written FNV-1a and
    /// `Pcg64::seed_from_u64` gave them before meshgaze-core: a rater's database row and
    /// sequence survive the switch.
    #[test]
    fn seeds_and_orders_keep_their_values() {
        let by_hand = |study_seed: u64, rater: &str| {
            let fnv = rater.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
                (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
            });
            fnv ^ study_seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
        };
        for (seed, rater) in [(1, "alice"), (7, "P01.a-b_c"), (u64::MAX, "x")] {
            assert_eq!(rater_seed(seed, rater), by_hand(seed, rater));
        }
        use rand::SeedableRng;
        let mut old = rand_pcg::Pcg64::seed_from_u64(rater_seed(1, "alice"));
        let mut order: Vec<usize> = (0..40).collect();
        order.shuffle(&mut old);
        let sides: Vec<bool> = (0..40).map(|_| old.random_bool(0.5)).collect();
        let now = presentations(rater_seed(1, "alice"), 40);
        assert_eq!(now.iter().map(|p| p.trial).collect::<Vec<_>>(), order);
        assert!(now.iter().all(|p| p.a_left == sides[p.trial]));
    }

    #[test]
    fn sides_are_balanced_by_chance() {
        // Over 2000 draws, A's share on the left is 0.5 within 4 standard errors.
        let mut left = 0usize;
        let raters = 100;
        for r in 0..raters {
            left += presentations(rater_seed(7, &format!("r{r}")), 20)
                .iter()
                .filter(|p| p.a_left)
                .count();
        }
        let share = left as f64 / (20 * raters) as f64;
        assert!(
            (share - 0.5).abs() < 4.0 * (0.25f64 / 2000.0).sqrt(),
            "{share}"
        );
    }

    #[test]
    fn rater_ids_are_checked() {
        assert!(check_rater_id("P01.a-b_c").is_ok());
        for bad in ["", "a b", "x;y", "ü", &"x".repeat(65)] {
            assert!(check_rater_id(bad).is_err(), "{bad}");
        }
    }
}

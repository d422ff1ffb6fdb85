//! Metrics: the last stage of the pipeline, comparing saliency maps.

/// Pearson's linear correlation coefficient (CC) of two maps of equal length. `None` when the
/// lengths differ, a map is empty, or either map is constant (CC is undefined there).
pub fn cc<T: Copy + Into<f64>>(a: &[T], b: &[T]) -> Option<f64> {
    if a.len() != b.len() || a.is_empty() {
        return None;
    }
    let n = a.len() as f64;
    let ma = a.iter().map(|&x| x.into()).sum::<f64>() / n;
    let mb = b.iter().map(|&x| x.into()).sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        let (dx, dy) = (x.into() - ma, y.into() - mb);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cc_by_hand() {
        assert!((cc(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.0]).unwrap() - 1.0).abs() < 1e-12);
        assert!((cc(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]).unwrap() + 1.0).abs() < 1e-12);
        // x = (1, 2, 3, 4), y = (1, 3, 2, 4): cov = 4, var_x = var_y = 5 -> 0.8.
        assert!((cc(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]).unwrap() - 0.8).abs() < 1e-12);
        assert_eq!(cc(&[1.0, 1.0], &[1.0, 2.0]), None);
        assert!((cc(&[1.0f64, 2.0], &[5.0f64, 7.0]).unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(cc(&[1.0f32], &[1.0, 2.0]), None);
    }
}

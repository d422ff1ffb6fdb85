//! DGCNN (Wang et al. 2019) as a per-point saliency regressor: four EdgeConv layers (64, 64,
//! 128, 256) on a k-nearest-neighbour graph recomputed in each layer's input feature space
//! (xyz for the first), their concatenation embedded to 1024 and max-pooled to a global
//! feature, then the head 512-256-128-1 over [local, global].
//!
//! EdgeConv is `x'_i = max_j ReLU(theta (x_j - x_i) + phi x_i + b)` over the k neighbours j of
//! i (the paper's eq. 8, itself included). ReLU is monotone and the `x_i` terms do not depend
//! on j, so it is computed exactly as `ReLU((phi - theta) x_i + b + max_j theta x_j)`: one
//! product per point instead of per edge.

use candle_core::{DType, Device, Result, Tensor};
use rayon::prelude::*;

use super::net::{push_seg_head, scaled, ParamSpec, Weights};

/// EdgeConv output widths before the width multiplier.
const EDGE: [usize; 4] = [64, 64, 128, 256];
const EMBED: usize = 1024;

pub fn specs(width: f32) -> Vec<ParamSpec> {
    let mut s = Vec::new();
    let mut cin = super::points::FEATURES;
    let mut cat = 0;
    for (l, &c) in EDGE.iter().enumerate() {
        let c = scaled(c, width);
        for part in ["theta", "phi"] {
            s.push(ParamSpec {
                name: format!("edge.{l}.{part}"),
                shape: vec![c, cin],
                fan_in: 2 * cin,
            });
        }
        s.push(ParamSpec {
            name: format!("edge.{l}.bias"),
            shape: vec![c],
            fan_in: 0,
        });
        cat += c;
        cin = c;
    }
    let e = scaled(EMBED, width);
    super::net::push_linear(&mut s, "embed", cat, e, cat, true);
    push_seg_head(&mut s, cat, e, width);
    s
}

/// One logit per point for `x` (n, 6), with `k` neighbours per point (at most n).
pub fn forward(w: &Weights, x: &Tensor, k: usize) -> Result<Tensor> {
    let n = x.dim(0)?;
    let k = k.min(n).max(1);
    let mut h = x.clone();
    let mut feats = Vec::with_capacity(EDGE.len());
    for l in 0..EDGE.len() {
        let graph = if l == 0 {
            x.narrow(1, 0, 3)?
        } else {
            h.clone()
        };
        h = edge_conv(w, l, &h, &knn(&graph, k)?, k)?;
        feats.push(h.clone());
    }
    let local = Tensor::cat(&feats, 1)?;
    let e = w.linear("embed", &local)?.relu()?;
    w.seg_head(&local, &e.max_keepdim(0)?)
}

/// EdgeConv layer `l` on `h` (n, c) over the graph `idx` (n*k neighbour indices), factored.
fn edge_conv(w: &Weights, l: usize, h: &Tensor, idx: &Tensor, k: usize) -> Result<Tensor> {
    let n = h.dim(0)?;
    let theta = w.get(&format!("edge.{l}.theta"))?;
    let phi = w.get(&format!("edge.{l}.phi"))?;
    let centre = h.matmul(&(phi - theta)?.t()?)?;
    let centre = centre.broadcast_add(w.get(&format!("edge.{l}.bias"))?)?;
    let nb = h.matmul(&theta.t()?)?;
    let c = nb.dim(1)?;
    let nb = nb.index_select(idx, 0)?.reshape((n, k, c))?.max(1)?;
    (centre + nb)?.relu()
}

/// The `k` nearest points of each row of `x` (n, c) in Euclidean distance, the point itself
/// included, as n*k row indices (ties broken by index, so the graph is deterministic).
pub fn knn(x: &Tensor, k: usize) -> Result<Tensor> {
    let x = x.detach();
    let n = x.dim(0)?;
    let sq = x.sqr()?.sum_keepdim(1)?.t()?;
    let mut idx = Vec::with_capacity(n * k);
    const ROWS: usize = 512;
    for start in (0..n).step_by(ROWS) {
        let rows = ROWS.min(n - start);
        // |x_j|^2 - 2 x_i . x_j: the squared distance less |x_i|^2, the same along a row.
        let d = x
            .narrow(0, start, rows)?
            .matmul(&x.t()?)?
            .affine(-2.0, 0.0)?;
        let d = d.broadcast_add(&sq)?.flatten_all()?;
        match d.dtype() {
            DType::F64 => idx.extend(select(&d.to_vec1::<f64>()?, n, k)),
            _ => idx.extend(select(&d.to_dtype(DType::F32)?.to_vec1::<f32>()?, n, k)),
        }
    }
    Tensor::from_vec(idx, n * k, &Device::Cpu)
}

/// Per row of `d` (rows of length n), the indices of its k smallest entries.
fn select<T: PartialOrd + Copy + Send + Sync>(d: &[T], n: usize, k: usize) -> Vec<u32> {
    d.par_chunks(n)
        .flat_map_iter(|row| {
            let mut order: Vec<(T, u32)> = row.iter().copied().zip(0u32..).collect();
            let cmp = |a: &(T, u32), b: &(T, u32)| {
                a.0.partial_cmp(&b.0)
                    .unwrap_or(std::cmp::Ordering::Equal)
                    .then(a.1.cmp(&b.1))
            };
            if k < n {
                order.select_nth_unstable_by(k - 1, cmp);
            }
            order.truncate(k);
            order.into_iter().map(|(_, j)| j)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::net::init;
    use meshgaze_core::seed::stream;
    use rand::Rng;

    fn random(n: usize, c: usize, seed: u64) -> Vec<f64> {
        let mut rng = stream(&[seed]);
        (0..n * c).map(|_| rng.random_range(-1.0..1.0)).collect()
    }

    #[test]
    fn knn_finds_the_nearest_points_themselves_included() {
        let (n, c, k) = (700, 5, 6);
        let v = random(n, c, 1);
        let idx = knn(
            &Tensor::from_vec(v.clone(), (n, c), &Device::Cpu).unwrap(),
            k,
        )
        .unwrap();
        let idx = idx.to_vec1::<u32>().unwrap();
        for i in [0, 311, 699] {
            let d = |j: usize| {
                (0..c)
                    .map(|a| (v[i * c + a] - v[j * c + a]).powi(2))
                    .sum::<f64>()
            };
            let mut all: Vec<usize> = (0..n).collect();
            all.sort_by(|&a, &b| d(a).total_cmp(&d(b)));
            let mut got: Vec<usize> = idx[i * k..(i + 1) * k]
                .iter()
                .map(|&j| j as usize)
                .collect();
            got.sort_by(|&a, &b| d(a).total_cmp(&d(b)));
            assert_eq!(got, all[..k]);
            assert_eq!(got[0], i);
        }
    }

    /// The factored EdgeConv equals the literal one: an MLP on (x_i, x_j - x_i) per edge, then
    /// the maximum over the neighbours.
    #[test]
    fn factored_edgeconv_is_the_literal_edgeconv() {
        let (n, k) = (40, 5);
        let host = init(&specs(0.125), 2);
        let w = Weights::from_host(&host, DType::F64).unwrap();
        let x = Tensor::from_vec(random(n, 6, 3), (n, 6), &Device::Cpu).unwrap();
        let idx = knn(&x.narrow(1, 0, 3).unwrap(), k).unwrap();
        let idx_v = idx.to_vec1::<u32>().unwrap();
        let theta = w.get("edge.0.theta").unwrap().to_vec2::<f64>().unwrap();
        let phi = w.get("edge.0.phi").unwrap().to_vec2::<f64>().unwrap();
        let b = w.get("edge.0.bias").unwrap().to_vec1::<f64>().unwrap();
        let xv = x.to_vec2::<f64>().unwrap();
        // The first layer by hand.
        let literal: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..theta.len())
                    .map(|o| {
                        idx_v[i * k..(i + 1) * k]
                            .iter()
                            .map(|&j| {
                                let j = j as usize;
                                let s: f64 = (0..6)
                                    .map(|a| {
                                        theta[o][a] * (xv[j][a] - xv[i][a]) + phi[o][a] * xv[i][a]
                                    })
                                    .sum();
                                (s + b[o]).max(0.0)
                            })
                            .fold(f64::NEG_INFINITY, f64::max)
                    })
                    .collect()
            })
            .collect();
        let factored = edge_conv(&w, 0, &x, &idx, k)
            .unwrap()
            .to_vec2::<f64>()
            .unwrap();
        for (a, b) in literal.iter().flatten().zip(factored.iter().flatten()) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
        let logits = forward(&w, &x, k).unwrap();
        assert_eq!(logits.dims(), &[n]);
    }
}

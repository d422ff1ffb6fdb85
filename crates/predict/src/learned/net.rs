//! What PointNet and DGCNN share: named parameters with their shapes, He-uniform
//! initialisation (He et al. 2015) drawn from the project's seed streams, and fully connected
//! layers on a (points x channels) matrix. There is no normalisation layer: a step sees one
//! shape, so batch statistics would be the shape's own and differ between training and
//! prediction; without them the network is the same function at both.

use std::collections::BTreeMap;

use candle_core::{DType, Device, Result, Tensor, Var};
use meshgaze_core::seed::stream;
use rand::Rng;

use super::{dgcnn, pointnet, purpose, Architecture};

/// One parameter tensor: its name, shape and fan-in (0 for a bias, which starts at zero).
#[derive(Debug, Clone, PartialEq)]
pub struct ParamSpec {
    pub name: String,
    pub shape: Vec<usize>,
    pub fan_in: usize,
}

/// Parameters on the host: name -> (shape, values, row-major), in name order.
pub type HostWeights = BTreeMap<String, (Vec<usize>, Vec<f32>)>;

/// A hidden width `c` scaled by the width multiplier (at least 1).
pub fn scaled(c: usize, width: f32) -> usize {
    ((c as f32 * width).round() as usize).max(1)
}

/// Adds a fully connected layer `prefix` (`weight` of shape (out, in), as PyTorch stores it,
/// and a `bias` if asked); `fan_in` is the inputs of the whole layer it is part of.
pub fn push_linear(
    specs: &mut Vec<ParamSpec>,
    prefix: &str,
    cin: usize,
    cout: usize,
    fan_in: usize,
    bias: bool,
) {
    specs.push(ParamSpec {
        name: format!("{prefix}.weight"),
        shape: vec![cout, cin],
        fan_in,
    });
    if bias {
        specs.push(ParamSpec {
            name: format!("{prefix}.bias"),
            shape: vec![cout],
            fan_in: 0,
        });
    }
}

/// The parameters of `arch` at `width`.
pub fn specs(arch: Architecture, width: f32) -> Vec<ParamSpec> {
    match arch {
        Architecture::PointNet => pointnet::specs(width),
        Architecture::Dgcnn => dgcnn::specs(width),
    }
}

/// Initial values: weights uniform in +-sqrt(6 / fan_in) (He-uniform, for ReLU layers), biases
/// zero; parameter `i` (in spec order) draws from `stream(&[seed, INIT, i])`.
pub fn init(specs: &[ParamSpec], seed: u64) -> HostWeights {
    specs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let n: usize = s.shape.iter().product();
            let values = if s.fan_in == 0 {
                vec![0.0; n]
            } else {
                let bound = (6.0 / s.fan_in as f64).sqrt();
                let mut rng = stream(&[seed, purpose::INIT, i as u64]);
                (0..n)
                    .map(|_| rng.random_range(-bound..bound) as f32)
                    .collect()
            };
            (s.name.clone(), (s.shape.clone(), values))
        })
        .collect()
}

/// The parameters as tensors of one dtype (F32 to train and predict, F64 for the gradient
/// check), looked up by name.
#[derive(Debug, Clone)]
pub struct Weights(BTreeMap<String, Tensor>);

impl Weights {
    pub fn from_host(host: &HostWeights, dtype: DType) -> Result<Self> {
        let mut map = BTreeMap::new();
        for (name, (shape, values)) in host {
            let t = Tensor::from_vec(values.clone(), shape.as_slice(), &Device::Cpu)?;
            map.insert(name.clone(), t.to_dtype(dtype)?);
        }
        Ok(Self(map))
    }

    /// Trainable copies: the weights read the variables, so an optimiser step moves both.
    pub fn vars(host: &HostWeights, dtype: DType) -> Result<(Self, Vec<Var>)> {
        let mut vars = Vec::new();
        let mut map = BTreeMap::new();
        for (name, t) in Self::from_host(host, dtype)?.0 {
            let v = Var::from_tensor(&t)?;
            map.insert(name, v.as_tensor().clone());
            vars.push(v);
        }
        Ok((Self(map), vars))
    }

    pub fn to_host(&self) -> Result<HostWeights> {
        self.0
            .iter()
            .map(|(name, t)| {
                let values = t.flatten_all()?.to_dtype(DType::F32)?.to_vec1::<f32>()?;
                Ok((name.clone(), (t.dims().to_vec(), values)))
            })
            .collect()
    }

    pub fn iter(&self) -> impl Iterator<Item = (&String, &Tensor)> {
        self.0.iter()
    }

    pub fn get(&self, name: &str) -> Result<&Tensor> {
        self.0
            .get(name)
            .ok_or_else(|| candle_core::Error::Msg(format!("no parameter {name}")))
    }

    /// `x W^T + b` for the layer `prefix` (no bias if it has none): x is (n, in).
    pub fn linear(&self, prefix: &str, x: &Tensor) -> Result<Tensor> {
        let y = x.matmul(&self.get(&format!("{prefix}.weight"))?.t()?)?;
        match self.0.get(&format!("{prefix}.bias")) {
            Some(b) => y.broadcast_add(b),
            None => Ok(y),
        }
    }

    /// The segmentation head both networks end with: `head.0` over [local, global] (split in
    /// `head.0.local` and `head.0.global`, so the global row is multiplied once, not per
    /// point), then `head.1`, `head.2` with ReLU and `head.3` to one logit per point.
    pub fn seg_head(&self, local: &Tensor, global: &Tensor) -> Result<Tensor> {
        let g = self.linear("head.0.global", global)?;
        let h = self
            .linear("head.0.local", local)?
            .broadcast_add(&g)?
            .relu()?;
        let h = self.linear("head.1", &h)?.relu()?;
        let h = self.linear("head.2", &h)?.relu()?;
        self.linear("head.3", &h)?.squeeze(1)
    }
}

/// Adds the segmentation head's parameters for `local` and `global` input channels.
pub fn push_seg_head(specs: &mut Vec<ParamSpec>, local: usize, global: usize, width: f32) {
    let (c512, c256, c128) = (scaled(512, width), scaled(256, width), scaled(128, width));
    push_linear(specs, "head.0.local", local, c512, local + global, true);
    push_linear(specs, "head.0.global", global, c512, local + global, false);
    push_linear(specs, "head.1", c512, c256, c512, true);
    push_linear(specs, "head.2", c256, c128, c256, true);
    push_linear(specs, "head.3", c128, 1, c128, true);
}

/// A network: its architecture, neighbourhood size (DGCNN) and weights.
#[derive(Debug, Clone)]
pub struct Net {
    pub arch: Architecture,
    pub k: usize,
    pub weights: Weights,
}

impl Net {
    /// One logit per point for features `x` of shape (n, 6).
    pub fn forward(&self, x: &Tensor) -> Result<Tensor> {
        match self.arch {
            Architecture::PointNet => pointnet::forward(&self.weights, x),
            Architecture::Dgcnn => dgcnn::forward(&self.weights, x, self.k),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learned::loss;

    #[test]
    fn widths_scale_and_init_is_seeded_he_uniform() {
        assert_eq!(scaled(64, 0.5), 32);
        assert_eq!(scaled(64, 0.001), 1);
        let s = specs(Architecture::PointNet, 1.0);
        let a = init(&s, 7);
        assert_eq!(a, init(&s, 7));
        assert_ne!(a, init(&s, 8));
        let (shape, w) = &a["feat.4.weight"];
        assert_eq!(shape, &[1024, 128]);
        let bound = (6.0f32 / 128.0).sqrt();
        assert!(w.iter().all(|v| v.abs() <= bound));
        let var = w.iter().map(|v| v * v).sum::<f32>() / w.len() as f32;
        assert!(
            (var - 2.0 / 128.0).abs() < 0.002,
            "He variance 2 / fan_in: {var}"
        );
        assert!(a["feat.4.bias"].1.iter().all(|&v| v == 0.0));
    }

    /// Candle's backward gradients of the loss match central differences in F64, for two
    /// entries (the largest gradient and the middle one) of every parameter of tiny PointNet
    /// and DGCNN.
    #[test]
    fn gradients_match_finite_differences() {
        for arch in [Architecture::PointNet, Architecture::Dgcnn] {
            let width = 0.125;
            let host = init(&specs(arch, width), 3);
            let (weights, vars) = Weights::vars(&host, DType::F64).unwrap();
            let net = Net {
                arch,
                k: 4,
                weights,
            };
            let n = 24;
            let mut rng = stream(&[5]);
            let x: Vec<f64> = (0..n * 6).map(|_| rng.random_range(-0.5..0.5)).collect();
            let x = Tensor::from_vec(x, (n, 6), &Device::Cpu).unwrap();
            let t: Vec<f64> = (0..n).map(|_| rng.random_range(0.0..1.0)).collect();
            let t = Tensor::from_vec(loss::target_distribution(&t), n, &Device::Cpu).unwrap();
            let eval = || -> f64 {
                let l = loss::saliency_loss(&net.forward(&x).unwrap(), &t).unwrap();
                l.to_scalar::<f64>().unwrap()
            };
            let l = loss::saliency_loss(&net.forward(&x).unwrap(), &t).unwrap();
            let grads = l.backward().unwrap();
            let (mut checked, mut live) = (0, 0);
            for var in &vars {
                let g = grads.get(var).unwrap().flatten_all().unwrap();
                let g = g.to_vec1::<f64>().unwrap();
                let base = var.flatten_all().unwrap().to_vec1::<f64>().unwrap();
                let top = (0..g.len()).fold(0, |m, i| if g[i].abs() > g[m].abs() { i } else { m });
                live += usize::from(g[top].abs() > 1e-5);
                for &i in &[top, base.len() / 2] {
                    let h = 1e-5;
                    let at = |d: f64| {
                        let mut v = base.clone();
                        v[i] += d;
                        var.set(&Tensor::from_vec(v, var.shape(), &Device::Cpu).unwrap())
                            .unwrap();
                        eval()
                    };
                    let fd = (at(h) - at(-h)) / (2.0 * h);
                    at(0.0);
                    let err = (fd - g[i]).abs() / fd.abs().max(g[i].abs()).max(1e-6);
                    assert!(
                        err < 1e-4,
                        "{arch:?} {:?}[{i}]: {} vs {fd}",
                        var.shape(),
                        g[i]
                    );
                    checked += 1;
                }
            }
            assert_eq!(checked, 2 * host.len());
            // Every tensor has a live gradient but the last bias: softmax ignores a shift.
            assert_eq!(live, host.len() - 1, "{arch:?}");
        }
    }
}

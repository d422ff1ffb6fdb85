//! The Euclidean baseline: Eq. 9 with straight-line distances between face centroids, cut at
//! the same 3 sigma. It ignores the surface, so it leaks across gaps: that is the point of the
//! ablation.
//!
//! The sum is evaluated pair by pair, with no approximation beyond single-precision rounding:
//! faces are grouped into blocks (grid cells of side sigma); for each block the hit faces
//! within the cut-off of its bounding box are gathered once from a grid of cells of side
//! sigma / 4 (hit faces counting-sorted by cell, so a row of cells along x is one contiguous
//! run), as offsets from the block's centre, and every face of the block then sums over them
//! several at a time with SIMD (`meshgaze_core::lanes`). Offsets are small, so single precision keeps
//! about 1e-6 relative accuracy (sums are carried in double precision between batches of 256
//! hits); the test `euclidean_matches_the_double_precision_sum` brackets the result, to 1e-6 of
//! the peak, between exact double-precision sums with the cut-off moved by 1e-6 either way.

use glam::DVec3;
use meshgaze_mesh::Mesh;
use rayon::prelude::*;

use meshgaze_core::lanes::{dispatch, exp2_f32};

/// Side of the blocks of faces that share one gathering of hit faces, in sigma.
const BLOCK_SIGMAS: f64 = 1.0;

/// Side of the grid cells that hit faces are sorted into, in sigma.
const CELL_SIGMAS: f64 = 0.25;

/// Hits are summed in this many lanes at a time.
const LANES: usize = 16;

/// `S_diff(f) = sum_c S_raw(c) exp(-|x_c - x_f|^2 / (2 sigma^2))` over `|x_c - x_f| <= cutoff`,
/// `x` the face centroids and `c` the faces with `S_raw(c) > 0`, sigma = `sigma_length` and
/// `cutoff` in mesh units. The result does not depend on
/// the number of threads or on the CPU's instruction set.
pub(crate) fn euclidean_diffuse(
    mesh: &Mesh,
    values: &[f64],
    sigma_length: f64,
    cutoff: f64,
) -> Vec<f64> {
    let nf = values.len();
    let mut out = vec![0.0; nf];
    if !(sigma_length > 0.0 && cutoff >= 0.0 && cutoff.is_finite()) || nf == 0 {
        // The kernel is a delta.
        for (o, &v) in out.iter_mut().zip(values) {
            if v > 0.0 {
                *o = v;
            }
        }
        return out;
    }
    let centroids: Vec<DVec3> = mesh
        .face_centroids()
        .iter()
        .take(nf)
        .map(|c| c.as_dvec3())
        .collect();
    let nf = centroids.len();
    let sources: Vec<u32> = (0..nf as u32)
        .filter(|&f| values[f as usize] > 0.0)
        .collect();
    if sources.is_empty() {
        return out;
    }
    let grid = Grid::new(&centroids, values, &sources, CELL_SIGMAS * sigma_length);
    drop(sources);

    // Blocks: faces sorted by their cell of side BLOCK_SIGMAS * sigma.
    let side = BLOCK_SIGMAS * sigma_length;
    let mut keyed: Vec<((i64, i64, i64), u32)> = (0..nf)
        .into_par_iter()
        .map(|f| {
            let q = (centroids[f] / side).floor();
            ((q.z as i64, q.y as i64, q.x as i64), f as u32)
        })
        .collect();
    keyed.par_sort_unstable();
    let mut starts = vec![0usize];
    for i in 1..nf {
        if keyed[i].0 != keyed[i - 1].0 {
            starts.push(i);
        }
    }
    starts.push(nf);
    let order: Vec<u32> = keyed.into_iter().map(|k| k.1).collect();

    // Offsets from a block's centre in units of sigma * sqrt(2 / log2(e)), so that the kernel
    // is 2^-(d^2).
    let scale = (0.5 * std::f64::consts::LOG2_E).sqrt() / sigma_length;
    let limit = ((cutoff * scale) * (cutoff * scale)) as f32;
    let sums: Vec<Vec<f64>> = starts
        .par_windows(2)
        .map_init(Candidates::default, |cand, w| {
            let faces = &order[w[0]..w[1]];
            let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            for &f in faces {
                lo = lo.min(centroids[f as usize]);
                hi = hi.max(centroids[f as usize]);
            }
            let centre = (lo + hi) * 0.5;
            let mut sums = vec![0.0; faces.len()];
            dispatch(
                #[inline(always)]
                || {
                    grid.gather(lo, hi, cutoff, centre, scale, cand);
                    let targets: Vec<[f32; 3]> = faces
                        .iter()
                        .map(|&f| {
                            ((centroids[f as usize] - centre) * scale)
                                .as_vec3()
                                .to_array()
                        })
                        .collect();
                    block_sums(cand, &targets, limit, &mut sums)
                },
            );
            sums
        })
        .collect();
    for (w, s) in starts.windows(2).zip(sums) {
        for (&f, v) in order[w[0]..w[1]].iter().zip(s) {
            out[f as usize] = v;
        }
    }
    out
}

/// `v.floor()` as an integer, for `|v| < 2^62`, without a library call.
#[inline(always)]
fn floor(v: f64) -> i64 {
    let t = v as i64;
    t - i64::from((t as f64) > v)
}

/// Hit faces (centroid and mass) sorted by the cells of a grid (x fastest), with the start of
/// each cell's run: the cells of one row along x are one contiguous run.
struct Grid {
    side: f64,
    /// The lowest cell and the grid's size in cells.
    origin: [i64; 3],
    dims: [usize; 3],
    /// `start[c]..start[c + 1]`: cell `c`'s hits.
    start: Vec<u32>,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    mass: Vec<f64>,
}

impl Grid {
    fn new(centroids: &[DVec3], values: &[f64], sources: &[u32], side: f64) -> Grid {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for &f in sources {
            lo = lo.min(centroids[f as usize]);
            hi = hi.max(centroids[f as usize]);
        }
        // Cells no smaller than needed to keep the grid to at most about 16 M cells, even for
        // hits spread over a flat sheet or a line (the extent is counted in cells per axis).
        let extent = (hi - lo).max(DVec3::splat(0.0));
        let mut side = side.max(f64::MIN_POSITIVE);
        let cells = |s: f64| (extent.x / s + 2.0) * (extent.y / s + 2.0) * (extent.z / s + 2.0);
        while cells(side) > 16e6 {
            side *= 1.25;
        }
        let origin = (lo / side).floor();
        let origin = [origin.x as i64, origin.y as i64, origin.z as i64];
        let coords = |p: DVec3| {
            let q = (p / side).floor();
            [
                (q.x as i64 - origin[0]).max(0) as usize,
                (q.y as i64 - origin[1]).max(0) as usize,
                (q.z as i64 - origin[2]).max(0) as usize,
            ]
        };
        let top = coords(hi);
        let dims = [top[0] + 1, top[1] + 1, top[2] + 1];
        let index = |c: [usize; 3]| (c[2] * dims[1] + c[1]) * dims[0] + c[0];
        // Counting sort by cell (ties in face order).
        let cells: Vec<u32> = sources
            .par_iter()
            .map(|&f| index(coords(centroids[f as usize])) as u32)
            .collect();
        let n = dims[0] * dims[1] * dims[2];
        let mut start = vec![0u32; n + 1];
        for &c in &cells {
            start[c as usize + 1] += 1;
        }
        for c in 0..n {
            start[c + 1] += start[c];
        }
        let mut next = start.clone();
        let mut sorted = vec![0u32; sources.len()];
        for (&f, &c) in sources.iter().zip(&cells) {
            sorted[next[c as usize] as usize] = f;
            next[c as usize] += 1;
        }
        let pick = |k: fn(DVec3) -> f64| -> Vec<f64> {
            sorted.iter().map(|&f| k(centroids[f as usize])).collect()
        };
        Grid {
            side,
            origin,
            dims,
            start,
            x: pick(|p| p.x),
            y: pick(|p| p.y),
            z: pick(|p| p.z),
            mass: sorted.iter().map(|&f| values[f as usize]).collect(),
        }
    }

    /// Collects into `out` the hits within `radius` of the box `[lo, hi]` (a few more: whole
    /// cells are taken) as their offsets from `centre` times `scale`, in single precision.
    #[inline(always)]
    fn gather(
        &self,
        lo: DVec3,
        hi: DVec3,
        radius: f64,
        centre: DVec3,
        scale: f64,
        out: &mut Candidates,
    ) {
        out.clear();
        let s = self.side;
        let inv = 1.0 / s;
        let span = |a: f64, b: f64, axis: usize| {
            let first = (floor(a * inv) - self.origin[axis]).max(0);
            let last = (floor(b * inv) - self.origin[axis]).min(self.dims[axis] as i64 - 1);
            first..=last
        };
        // Distance from the interval [a, b] to the cell [c, c + s].
        let gap = |a: f64, b: f64, c: f64| (c - b).max(a - (c + s)).max(0.0);
        let r2 = radius * radius;
        let [nx, ny, _] = self.dims;
        for rz in span(lo.z - radius, hi.z + radius, 2) {
            let gz = gap(lo.z, hi.z, (rz + self.origin[2]) as f64 * s);
            if gz * gz > r2 {
                continue;
            }
            for ry in span(lo.y - radius, hi.y + radius, 1) {
                let gy = gap(lo.y, hi.y, (ry + self.origin[1]) as f64 * s);
                let rest = r2 - gz * gz - gy * gy;
                if rest < 0.0 {
                    continue;
                }
                let rx = rest.sqrt();
                let xs = span(lo.x - rx, hi.x + rx, 0);
                if xs.is_empty() {
                    continue;
                }
                let row = (rz as usize * ny + ry as usize) * nx;
                let a = self.start[row + *xs.start() as usize] as usize;
                let b = self.start[row + *xs.end() as usize + 1] as usize;
                if a == b {
                    continue;
                }
                let r = a..b;
                out.x.extend(
                    self.x[r.clone()]
                        .iter()
                        .map(|&v| ((v - centre.x) * scale) as f32),
                );
                out.y.extend(
                    self.y[r.clone()]
                        .iter()
                        .map(|&v| ((v - centre.y) * scale) as f32),
                );
                out.z.extend(
                    self.z[r.clone()]
                        .iter()
                        .map(|&v| ((v - centre.z) * scale) as f32),
                );
                out.mass.extend(self.mass[r].iter().map(|&v| v as f32));
            }
        }
        out.pad();
    }
}

/// Hits gathered for one block (see [`Grid::gather`]), padded with massless hits far away to a
/// multiple of [`LANES`].
#[derive(Default)]
struct Candidates {
    x: Vec<f32>,
    y: Vec<f32>,
    z: Vec<f32>,
    mass: Vec<f32>,
}

impl Candidates {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.z.clear();
        self.mass.clear();
    }

    fn pad(&mut self) {
        let pad = (LANES - self.mass.len() % LANES) % LANES;
        for _ in 0..pad {
            self.x.push(1e18);
            self.y.push(0.0);
            self.z.push(0.0);
            self.mass.push(0.0);
        }
    }
}

/// For each target's scaled offset, the kernel sum `sum m 2^-(d^2)` over the candidates with
/// `d^2 <= limit` (the cut-off).
#[inline(always)]
fn block_sums(c: &Candidates, targets: &[[f32; 3]], limit: f32, out: &mut [f64]) {
    /// Hits summed in single precision before they are added to the double-precision total.
    const BATCH: usize = 256;
    let n = c.mass.len();
    for (t, o) in targets.iter().zip(out.iter_mut()) {
        let mut total = [0.0f64; LANES];
        let mut start = 0;
        while start < n {
            let end = (start + BATCH).min(n);
            let mut acc = [0.0f32; LANES];
            let r = start..end;
            for (((x, y), z), m) in c.x[r.clone()]
                .chunks_exact(LANES)
                .zip(c.y[r.clone()].chunks_exact(LANES))
                .zip(c.z[r.clone()].chunks_exact(LANES))
                .zip(c.mass[r].chunks_exact(LANES))
            {
                for k in 0..LANES {
                    let (dx, dy, dz) = (t[0] - x[k], t[1] - y[k], t[2] - z[k]);
                    let d2 = dx * dx + dy * dy + dz * dz;
                    let g = exp2_f32(-d2);
                    acc[k] += if d2 <= limit { m[k] * g } else { 0.0 };
                }
            }
            for k in 0..LANES {
                total[k] += acc[k] as f64;
            }
            start = end;
        }
        *o = total.iter().sum();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshgaze_mesh::procedural;

    /// The SIMD sum against the exact double-precision one on meshes where hits are dense,
    /// sparse, uneven and on several parts, with the cut-off at 3 sigma and elsewhere: within
    /// 1e-6 of the peak plus the terms of hits within 1e-6 (relative) of the cut-off, which
    /// single precision may put on either side of it (the exact sums with the cut-off that much
    /// nearer and farther bracket the result).
    #[test]
    fn euclidean_matches_the_double_precision_sum() {
        let mut scene = procedural::demo_scene();
        scene.append(&procedural::icosphere(0.3, 4));
        for (name, mesh) in [
            ("plane", procedural::grid_plane(1.0, 120)),
            ("plates", procedural::parallel_plates(1.0, 60, 0.01)),
            ("scene", scene),
        ] {
            let nf = mesh.faces.len();
            for (every, cut) in [(1u64, 3.0), (7, 3.0), (3, 1.5)] {
                let hits: Vec<f64> = (0..nf as u64)
                    .map(|f| {
                        let h = f.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 40;
                        if h % every == 0 {
                            (1 + h % 9) as f64
                        } else {
                            0.0
                        }
                    })
                    .collect();
                let sigma = 0.02 * mesh.aabb_diagonal() as f64;
                let fast = euclidean_diffuse(&mesh, &hits, sigma, cut * sigma);
                let exact = |c: f64| {
                    crate::reference::euclidean_diffuse_reference(&mesh, &hits, sigma, c * sigma)
                };
                let (inner, mid, outer) = (
                    exact(cut * (1.0 - 1e-6)),
                    exact(cut),
                    exact(cut * (1.0 + 1e-6)),
                );
                let peak = mid.iter().copied().fold(0.0, f64::max);
                let tol = 1e-6 * peak;
                let mut worst: f64 = 0.0;
                for f in 0..nf {
                    assert!(
                        fast[f] >= inner[f] - tol && fast[f] <= outer[f] + tol,
                        "{name}: face {f}: {} outside [{}, {}]",
                        fast[f],
                        inner[f],
                        outer[f]
                    );
                    worst = worst.max((fast[f] - mid[f]).abs());
                }
                println!(
                    "{name}, every {every}, cut {cut}: largest difference {:.2e} of the peak",
                    worst / peak
                );
            }
        }
    }

    #[test]
    fn euclidean_does_not_depend_on_the_thread_count_or_the_instruction_set() {
        let mesh = procedural::icosphere(1.0, 4);
        let nf = mesh.faces.len();
        let hits: Vec<f64> = (0..nf).map(|f| (f % 5) as f64).collect();
        let sigma = 0.05;
        let run = |threads: usize| {
            let Ok(pool) = rayon::ThreadPoolBuilder::new().num_threads(threads).build() else {
                panic!("no thread pool");
            };
            pool.install(|| euclidean_diffuse(&mesh, &hits, sigma, 3.0 * sigma))
        };
        let one = run(1);
        assert_eq!(one, run(2));
        assert_eq!(one, run(3));
        // The plain (no SIMD dispatch) kernel on one block gives the same bits.
        let mut c = Candidates {
            x: (0..60).map(|i| 0.1 * i as f32).collect(),
            y: (0..60).map(|i| -0.2 * i as f32).collect(),
            z: vec![1.0; 60],
            mass: (0..60).map(|i| (i % 3) as f32).collect(),
        };
        c.pad();
        let targets = [[0.0, 0.0, 0.0], [0.3, -0.1, 0.2]];
        let (mut plain, mut fast) = (vec![0.0; 2], vec![0.0; 2]);
        block_sums(&c, &targets, 6.5, &mut plain);
        dispatch(|| block_sums(&c, &targets, 6.5, &mut fast));
        assert!(plain[0] > 0.0);
        assert_eq!(plain, fast);
    }
}

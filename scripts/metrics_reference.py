#!/usr/bin/env python3
"""Independent NumPy reference for the saliency metrics of meshgaze-metrics.

A straight port of the MIT saliency benchmark's MATLAB code (CC.m, KLdiv.m, similarity.m,
NSS.m, AUC_Judd.m, AUC_Borji.m, AUC_shuffled.m; Bylinskii et al.), on flat arrays: a mesh map
is one value per vertex (or face), which is what an image map is after `map(:)`. SE, the mean
squared error of the min-max normalized maps, is the one metric the benchmark does not have.

It draws a small seeded problem (300 locations) and writes the inputs and the scores to
crates/metrics/tests/fixtures/reference.json, which the Rust test tests/reference.rs loads;
the Rust tests never run Python. Regenerate (the file is checked in) with

    pip install numpy
    python3 scripts/metrics_reference.py

Conventions that MATLAB leaves to the platform, fixed here as in the Rust code:
- eps is MATLAB's eps = 2^-52 (numpy.finfo(float).eps).
- std is MATLAB's default, the sample standard deviation (ddof = 1).
- The thresholds `0:stepSize:max` are k * step for k = 0, 1, ..., K, with K the largest k
  such that k * step <= max (MATLAB's colon operator may differ in the last bit).
- AUC-Judd is computed without its jitter (jitter = 0), so that it is deterministic.
"""

import json
import os
import sys

import numpy as np

EPS = np.finfo(float).eps  # MATLAB's eps
SEED = 20240611
N = 300


def trapz(y, x):
    """MATLAB's trapz(x, y)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return float(np.sum((x[1:] - x[:-1]) * (y[1:] + y[:-1]) / 2.0))


def minmax(m):
    return (m - m.min()) / (m.max() - m.min())


def cc(s_map, gt_map):
    """CC.m: Pearson's correlation of the z-scored maps."""
    a = (s_map - s_map.mean()) / s_map.std(ddof=1)
    b = (gt_map - gt_map.mean()) / gt_map.std(ddof=1)
    a = a - a.mean()
    b = b - b.mean()
    return float(np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b)))


def kldiv(s_map, gt_map):
    """KLdiv.m: KL(gt || s) of the sum-normalized maps."""
    map1 = s_map / s_map.sum() if np.any(s_map) else s_map
    map2 = gt_map / gt_map.sum() if np.any(gt_map) else gt_map
    return float(np.sum(map2 * np.log(EPS + map2 / (map1 + EPS))))


def similarity(s_map, gt_map):
    """similarity.m: histogram intersection of the min-max, then sum-normalized maps."""
    map1 = minmax(s_map)
    map1 = map1 / map1.sum()
    map2 = minmax(gt_map)
    map2 = map2 / map2.sum()
    return float(np.sum(np.minimum(map1, map2)))


def se(s_map, gt_map):
    """Mean squared error of the min-max normalized maps."""
    return float(np.mean((minmax(s_map) - minmax(gt_map)) ** 2))


def nss(s_map, fixation_map):
    """NSS.m: mean of the z-scored map at the fixated locations."""
    m = (s_map - s_map.mean()) / s_map.std(ddof=1)
    return float(np.mean(m[fixation_map.astype(bool)]))


def auc_judd(s_map, fixation_map):
    """AUC_Judd.m with jitter = 0."""
    s = minmax(s_map)
    f = fixation_map.astype(bool)
    sth = s[f]
    n_fix = len(sth)
    n_pix = len(s)
    all_threshes = np.sort(sth)[::-1]
    tp = np.zeros(n_fix + 2)
    fp = np.zeros(n_fix + 2)
    tp[-1] = 1.0
    fp[-1] = 1.0
    for i in range(n_fix):
        thresh = all_threshes[i]
        above = np.sum(s >= thresh)
        tp[i + 1] = (i + 1) / n_fix
        fp[i + 1] = (above - (i + 1)) / (n_pix - n_fix)
    return trapz(tp, fp)


def thresholds(top, step):
    """`fliplr(0:stepSize:top)` as k * step, largest k with k * step <= top."""
    k = int(np.floor(top / step))
    while (k + 1) * step <= top:
        k += 1
    while k > 0 and k * step > top:
        k -= 1
    return (np.arange(k + 1) * step)[::-1]


def roc_split(sth, curfix, step):
    """The area of one split of AUC_Borji.m / AUC_shuffled.m (positives sth, negatives
    curfix, both values of the min-max normalized map)."""
    all_threshes = thresholds(max(sth.max(), curfix.max()), step)
    tp = np.zeros(len(all_threshes) + 2)
    fp = np.zeros(len(all_threshes) + 2)
    tp[-1] = 1.0
    fp[-1] = 1.0
    for i, thresh in enumerate(all_threshes):
        tp[i + 1] = np.sum(sth >= thresh) / len(sth)
        fp[i + 1] = np.sum(curfix >= thresh) / len(curfix)
    return trapz(tp, fp)


def auc_with_negatives(s_map, positives, negatives, step):
    """One split with given positive and negative indices (repeats count)."""
    s = minmax(s_map)
    return roc_split(s[positives], s[negatives], step)


def auc_borji(s_map, fixation_map, rng, n_splits=100, step=0.1):
    """AUC_Borji.m: negatives uniform over all locations, with replacement."""
    s = minmax(s_map)
    sth = s[fixation_map.astype(bool)]
    r = rng.integers(0, len(s), size=(len(sth), n_splits))
    return float(np.mean([roc_split(sth, s[r[:, i]], step) for i in range(n_splits)]))


def auc_shuffled(s_map, fixation_map, other_map, rng, n_splits=100, step=0.1):
    """AUC_shuffled.m: negatives from the fixated locations of other stimuli, without
    replacement within a split."""
    s = minmax(s_map)
    sth = s[fixation_map.astype(bool)]
    ind = np.flatnonzero(other_map > 0)
    n_oth = min(len(sth), len(ind))
    aucs = []
    for _ in range(n_splits):
        randind = ind[rng.permutation(len(ind))]
        aucs.append(roc_split(sth, s[randind[:n_oth]], step))
    return float(np.mean(aucs))


def scores(pred, truth, fix_idx):
    fmap = np.zeros(len(pred))
    fmap[fix_idx] = 1.0
    return {
        "cc": cc(pred, truth),
        "kl": kldiv(pred, truth),
        "sim": similarity(pred, truth),
        "se": se(pred, truth),
        "nss": nss(pred, fmap),
        "auc_judd": auc_judd(pred, fmap),
    }


def main():
    rng = np.random.default_rng(SEED)
    # float32 inputs, as the maps meshgaze writes; every score below is computed in float64.
    pred = rng.gamma(2.0, 1.0, N).astype(np.float32)
    truth = (rng.gamma(1.5, 2.0, N) * (rng.random(N) > 0.3)).astype(np.float32)
    fixations = np.sort(rng.choice(N, 30, replace=False))
    negatives = rng.integers(0, N, 60)  # with repeats
    mask = rng.random(N) > 0.25
    # Five levels only: ties everywhere, and values exactly on the thresholds.
    pred_ties = (np.round(pred / pred.max() * 4.0) / 4.0).astype(np.float32)

    p = pred.astype(np.float64)
    t = truth.astype(np.float64)
    pt = pred_ties.astype(np.float64)
    steps = [0.1, 0.05, 0.25]

    expected = scores(p, t, fixations)
    expected["auc_with_negatives"] = {
        str(s): auc_with_negatives(p, fixations, negatives, s) for s in steps
    }
    fmap = np.zeros(N)
    fmap[fixations] = 1.0
    other = np.zeros(N)
    other[negatives] = 1.0
    # Random splits: numpy's generator, not comparable draw for draw, only in expectation.
    expected["auc_borji_numpy_rng"] = auc_borji(p, fmap, np.random.default_rng(SEED + 1))
    expected["auc_shuffled_numpy_rng"] = auc_shuffled(
        p, fmap, other, np.random.default_rng(SEED + 2)
    )

    # The same scores on the masked locations alone, fixations inside the mask renumbered.
    keep = np.flatnonzero(mask)
    at = -np.ones(N, dtype=np.int64)
    at[keep] = np.arange(len(keep))
    fix_in = at[fixations]
    fix_in = fix_in[fix_in >= 0]
    masked = scores(p[keep], t[keep], fix_in)

    ties = {
        "auc_judd": auc_judd(pt, fmap),
        "auc_with_negatives": {
            str(s): auc_with_negatives(pt, fixations, negatives, s) for s in steps
        },
    }

    out = {
        "generator": "scripts/metrics_reference.py",
        "numpy": np.__version__,
        "seed": SEED,
        "eps": EPS,
        "pred": [float(v) for v in pred],
        "truth": [float(v) for v in truth],
        "pred_ties": [float(v) for v in pred_ties],
        "fixations": [int(v) for v in fixations],
        "negatives": [int(v) for v in negatives],
        "mask": [bool(v) for v in mask],
        "expected": expected,
        "masked": masked,
        "ties": ties,
    }
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    path = os.path.join(root, "crates", "metrics", "tests", "fixtures", "reference.json")
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path + ".tmp", "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    os.replace(path + ".tmp", path)
    json.dump({"expected": expected, "masked": masked, "ties": ties}, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()

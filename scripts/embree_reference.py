#!/usr/bin/env python3
"""Cast the rays dumped by meshgaze with Embree (through Open3D) and compare.

An independent check of meshgaze's caster and a same-machine speed baseline. First dump the
VCS rays of a recording and meshgaze's closest hits:

    cargo run --release -p meshgaze-sampling --example cast_bench -- \
        MESH RECORDING.csv SCENE.toml --reps 1 --dump DIR

then, with `pip install open3d-cpu numpy` (Open3D's wheel needs libusb-1.0-0 on Debian):

    python3 scripts/embree_reference.py DIR [--reps 3] [--order recording|spatial]

It prints Embree's scene build time and rays/s on 1 and 2 threads, and how many rays get a
different face from meshgaze, split into those at the same distance (a ray through a shared
edge or vertex, where both faces are right) and real disagreements. `--order spatial` casts the
rays in the order meshgaze's sampling casts them (`ray_order.npy`: samples along a Morton curve
of where they look), so that both casters get the same coherent order; cast_bench prints
meshgaze's own rate in both orders.
"""

import argparse
import os
import time

import numpy as np
import open3d as o3d


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dir", help="directory written by cast_bench --dump")
    ap.add_argument("--reps", type=int, default=3, help="casts per thread count (median)")
    ap.add_argument(
        "--order",
        choices=["recording", "spatial"],
        default="recording",
        help="ray order: as dumped, or meshgaze's spatial order (ray_order.npy)",
    )
    args = ap.parse_args()
    load = lambda name: np.load(os.path.join(args.dir, name))
    vertices = load("vertices.npy").reshape(-1, 3).astype(np.float32)
    triangles = load("triangles.npy").reshape(-1, 3).astype(np.uint32)
    rays = load("rays.npy").reshape(-1, 6).astype(np.float32)
    ours_face = load("hit_faces.npy")
    ours_t = load("hit_t.npy")
    order = load("ray_order.npy").astype(np.int64) if args.order == "spatial" else None
    print(
        f"{len(triangles)} faces, {len(rays)} rays in {args.order} order; Open3D {o3d.__version__}"
    )

    t0 = time.perf_counter()
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices), o3d.core.Tensor(triangles))
    # The BVH is built lazily by the first query: time a one-ray cast with the build.
    scene.cast_rays(o3d.core.Tensor(rays[:1]))
    print(f"Embree scene build (first query): {time.perf_counter() - t0:.3f} s")

    rays_t = o3d.core.Tensor(np.ascontiguousarray(rays if order is None else rays[order]))
    result = None
    for threads in (1, 2):
        times = []
        for _ in range(args.reps):
            t0 = time.perf_counter()
            result = scene.cast_rays(rays_t, nthreads=threads)
            times.append(time.perf_counter() - t0)
        med = sorted(times)[len(times) // 2]
        print(
            f"Embree cast_rays, {threads} thread(s): median {med:.3f} s, "
            f"{len(rays) / med / 1e6:.2f} M rays/s ({len(rays) / med / 1e6 / threads:.2f} per thread)"
        )

    theirs_face = result["primitive_ids"].numpy().astype(np.uint32)
    theirs_t = result["t_hit"].numpy()
    if order is not None:
        back_face, back_t = np.empty_like(theirs_face), np.empty_like(theirs_t)
        back_face[order], back_t[order] = theirs_face, theirs_t
        theirs_face, theirs_t = back_face, back_t
    theirs_face[~np.isfinite(theirs_t)] = np.iinfo(np.uint32).max
    differ = ours_face != theirs_face
    both = differ & np.isfinite(ours_t) & np.isfinite(theirs_t)
    rel = np.abs(ours_t[both] - theirs_t[both]) / np.maximum(np.abs(theirs_t[both]), 1e-30)
    same_distance = int((rel < 1e-5).sum())
    hit_miss = int(differ.sum() - both.sum())
    print(
        f"rays with a different face: {int(differ.sum())} of {len(rays)} "
        f"({differ.mean() * 100:.4f}%); at the same distance (within 1e-5): {same_distance}; "
        f"hit by one caster only: {hit_miss}; hits: meshgaze {int(np.isfinite(ours_t).sum())}, "
        f"Embree {int(np.isfinite(theirs_t).sum())}"
    )
    far = np.flatnonzero(both)[rel >= 1e-5]
    if len(far):
        # The nearer of the two hits, checked in double precision: how far inside its triangle
        # the ray passes (the smallest barycentric coordinate; negative is outside).
        ours_nearer = ours_t[far] < theirs_t[far]
        nearer_face = np.where(ours_nearer, ours_face[far], theirs_face[far])
        margin = barycentric_margin(vertices, triangles[nearer_face], rays[far])
        print(
            f"  at different distances: {len(far)} (nearer hit found by meshgaze in "
            f"{int(ours_nearer.sum())}, by Embree in {int((~ours_nearer).sum())}); the ray passes "
            f"within {np.abs(margin).max():.1e} (barycentric) of the nearer triangle's edge in all "
            f"of them, median {np.median(np.abs(margin)):.1e}"
        )


def barycentric_margin(vertices, tris, rays):
    """Smallest barycentric coordinate of each ray's intersection with its triangle (f64)."""
    a, b, c = (vertices[tris[:, k]].astype(np.float64) for k in range(3))
    o, d = rays[:, :3].astype(np.float64), rays[:, 3:].astype(np.float64)
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    s = o - a
    u = np.einsum("ij,ij->i", s, p) / det
    q = np.cross(s, e1)
    v = np.einsum("ij,ij->i", d, q) / det
    return np.minimum(np.minimum(u, v), 1.0 - u - v)


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""The bare job of `meshgaze sample`, as a Python script would do it: trimesh + Embree.

A same-machine baseline for the whole `sample` process. It reads the mesh with trimesh, the
rays that `cast_bench --dump DIR` wrote (so ray generation, the grazing filter and the
per-subject sums are not counted), casts them with Embree through trimesh's `embreex`
intersector, counts hits per face and saves `face_hits.npy`:

    pip install numpy trimesh embreex
    cargo run --release -p meshgaze-sampling --example cast_bench -- \
        MESH RECORDING.csv SCENE.toml --reps 1 --dump DIR
    /usr/bin/time -f "%e s" python3 scripts/peer_sample.py MESH DIR OUT_DIR

It prints its own stage times; time the whole process from outside.
"""

import argparse
import os
import time

import numpy as np
import trimesh
from trimesh.ray.ray_pyembree import RayMeshIntersector


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("mesh", help="the mesh (PLY, OBJ, ...)")
    ap.add_argument("dump", help="directory written by cast_bench --dump (rays.npy)")
    ap.add_argument("out", help="directory for face_hits.npy")
    args = ap.parse_args()
    t0 = time.perf_counter()
    mesh = trimesh.load(args.mesh, process=False, force="mesh")
    rays = np.load(os.path.join(args.dump, "rays.npy")).reshape(-1, 6)
    t1 = time.perf_counter()
    caster = RayMeshIntersector(mesh)
    faces = caster.intersects_first(rays[:, :3], rays[:, 3:])
    t2 = time.perf_counter()
    hit = faces[faces >= 0]
    counts = np.bincount(hit, minlength=len(mesh.faces)).astype(np.uint32)
    os.makedirs(args.out, exist_ok=True)
    np.save(os.path.join(args.out, "face_hits.npy"), counts)
    t3 = time.perf_counter()
    n = len(rays)
    print(
        f"{len(mesh.faces)} faces, {n} rays, {len(hit)} hits; load {t1 - t0:.2f} s, "
        f"scene + cast {t2 - t1:.2f} s ({n / (t2 - t1) / 1e6:.2f} M rays/s), "
        f"count + write {t3 - t2:.2f} s"
    )


if __name__ == "__main__":
    main()

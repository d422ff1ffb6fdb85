"""Run a ``meshgaze batch`` manifest as Ray tasks.

    python -m meshgaze.ray_batch --manifest dataset.toml --out DIR [--address auto]

Each item of the manifest is one Ray task that calls the batch library's per-item entry point
through this package (the same code as ``meshgaze batch``): it writes ``DIR/items/<item>/``,
``DIR/items/<item>.npz`` and the item's index row, atomically, skipping an item already done
with the same parameter hash. When every task has finished, the driver rebuilds the dataset
index (``index.csv``, ``index.json``) from the item folders, as ``meshgaze batch`` does, so
the outputs and index are those of ``meshgaze batch`` on the same manifest.

On a cluster, ``--address auto`` (or ``ray://HOST:10001``) joins the running cluster; every
node needs this package installed and the manifest, its inputs and ``DIR`` on a shared file
system at the same paths. Without ``--address`` a local Ray instance is started. A failing item
is recorded in the index and does not stop the others; a task lost with its node leaves its
item pending in the index, and rerunning the command finishes it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any, Callable, Dict, Iterable, List, Optional, Sequence, Tuple

from meshgaze import _meshgaze

#: One task's arguments: manifest path, item position in the manifest, output folder, force.
Task = Tuple[str, int, str, bool]


def run_item(manifest: str, index: int, out: str, force: bool) -> Dict[str, Any]:
    """Runs item ``index`` of ``manifest`` into ``out`` (the body of one task): its outcome,
    ``{"status": "built" | "skipped" | "failed", "row": <index row>}``."""
    return json.loads(_meshgaze.batch_run_item(manifest, index, out, force))


def items(manifest: str) -> List[str]:
    """The item names of ``manifest``, in manifest order (checks the manifest)."""
    return list(_meshgaze.batch_items(manifest))


def rebuild_index(manifest: str, out: str) -> Dict[str, Any]:
    """Writes ``index.csv`` and ``index.json`` from the item folders; returns the index."""
    return json.loads(_meshgaze.batch_rebuild_index(manifest, out))


class LocalExecutor:
    """Runs tasks on threads of this process (the heavy work releases the GIL)."""

    def __init__(self, workers: int = 1):
        self.workers = max(1, workers)

    def map(self, fn: Callable[..., Dict[str, Any]], tasks: Sequence[Task],
            done: Callable[[int, Any], None]) -> None:
        with ThreadPoolExecutor(self.workers) as pool:
            futures = [pool.submit(fn, *t) for t in tasks]
            for k, f in enumerate(futures):
                try:
                    done(k, f.result())
                except Exception as e:  # noqa: BLE001 - reported per item
                    done(k, e)


class RayExecutor:
    """Runs each task as a Ray task of ``task_cpus`` CPUs (the item's own threads)."""

    def __init__(self, address: Optional[str] = None, num_cpus: Optional[int] = None,
                 task_cpus: int = 1):
        import ray

        self.ray = ray
        if not ray.is_initialized():
            kwargs: Dict[str, Any] = {"address": address} if address else {}
            if num_cpus is not None and not address:
                kwargs["num_cpus"] = num_cpus
            ray.init(**kwargs, include_dashboard=False, log_to_driver=False)
        self.task_cpus = task_cpus

    def map(self, fn: Callable[..., Dict[str, Any]], tasks: Sequence[Task],
            done: Callable[[int, Any], None]) -> None:
        ray = self.ray
        remote = ray.remote(
            num_cpus=self.task_cpus,
            max_retries=1,
            runtime_env={"env_vars": {"RAYON_NUM_THREADS": str(self.task_cpus)}},
        )(fn)
        refs = [remote.remote(*t) for t in tasks]
        position = {ref: k for k, ref in enumerate(refs)}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    done(position[ref], ray.get(ref))
                except Exception as e:  # noqa: BLE001 - a lost task is reported, not fatal
                    done(position[ref], e)


def drive(manifest: str, out: str, executor: Any, force: bool = False,
          log: Callable[[str], None] = print) -> Dict[str, Any]:
    """Runs every item of ``manifest`` into ``out`` through ``executor``, then rebuilds the
    index. Returns ``{"outcomes": [...], "index": {...}, "wall_s": seconds}``; an item whose
    task raised has outcome ``{"status": "lost", "error": message}`` (its index row stays
    pending)."""
    t0 = time.perf_counter()
    names = items(manifest)
    manifest, out = os.path.abspath(manifest), os.path.abspath(out)
    Path(out).mkdir(parents=True, exist_ok=True)
    tasks: List[Task] = [(manifest, k, out, force) for k in range(len(names))]
    outcomes: List[Any] = [None] * len(tasks)
    finished = [0]

    def done(k: int, result: Any) -> None:
        if isinstance(result, Exception):
            result = {"status": "lost", "error": f"{type(result).__name__}: {result}"}
        outcomes[k] = result
        finished[0] += 1
        detail = result.get("row", {}).get("error") or result.get("error") or ""
        log(f"[{finished[0]}/{len(tasks)}] {names[k]}: {result['status']}"
            + (f": {detail}" if detail else ""))

    executor.map(run_item, tasks, done)
    index = rebuild_index(manifest, out)
    return {"outcomes": outcomes, "index": index, "wall_s": time.perf_counter() - t0}


def main(argv: Optional[Iterable[str]] = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m meshgaze.ray_batch",
        description="Run a meshgaze batch manifest as Ray tasks (same outputs and index as "
        "`meshgaze batch`).",
    )
    ap.add_argument("--manifest", required=True, help="the dataset manifest (TOML)")
    ap.add_argument("--out", required=True, help="output folder (shared by every node)")
    ap.add_argument("--address", help="Ray cluster to join (auto, ray://HOST:PORT); "
                    "default: start a local Ray instance")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance")
    ap.add_argument("--task-cpus", type=int, default=1, help="CPUs (threads) per item task")
    ap.add_argument("--force", action="store_true", help="rebuild items that are done")
    ap.add_argument("--local", action="store_true",
                    help="run the tasks on threads of this process instead of Ray")
    args = ap.parse_args(None if argv is None else list(argv))
    try:
        executor: Any = (LocalExecutor(args.num_cpus or os.cpu_count() or 1) if args.local
                         else RayExecutor(args.address, args.num_cpus, args.task_cpus))
        report = drive(args.manifest, args.out, executor, force=args.force)
    except _meshgaze.MeshgazeError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    statuses = [o["status"] for o in report["outcomes"]]
    counts = {s: statuses.count(s) for s in sorted(set(statuses))}
    print(f"{len(statuses)} items ({', '.join(f'{n} {s}' for s, n in counts.items())}) in "
          f"{report['wall_s']:.1f} s; index: {os.path.join(args.out, 'index.csv')}")
    return 0 if all(s in ("built", "skipped") for s in statuses) else 1


if __name__ == "__main__":
    sys.exit(main())

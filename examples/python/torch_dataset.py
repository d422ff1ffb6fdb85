"""A dataset's ground truth as a PyTorch-style dataset.

Reads the training exports of a ``meshgaze batch`` (or ``python -m meshgaze.ray_batch``)
output folder, ``OUT/items/<item>.npz``, each holding ``vertices`` (V, 3) float32, ``faces``
(F, 3) uint32 and per pipeline ``<pipeline>/vertex_saliency`` (V,), ``<pipeline>/face_saliency``
(F,) and, when the manifest asked for them, ``<pipeline>/subjects/<name>`` per-subject maps; an
item whose manifest entry gave a ``truth`` also holds ``truth/vertex_saliency`` (V,). After
``meshgaze study downstream``, ``OUT/folds.json`` says which fold holds out each item, so a network
of your own trains and tests on the same splits as the study's (``fold=K, split="train"|"test"``).

    python examples/python/torch_dataset.py OUT [--pipeline vcs_hcd] [--fold 0 --split test]

With PyTorch installed the class is a ``torch.utils.data.Dataset`` and items are tensors;
without it, it behaves the same with NumPy arrays (meshes differ in size, so batch with
``batch_size=None`` or a collate function of your own).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional

import numpy as np

try:  # PyTorch is optional.
    import torch
    from torch.utils.data import Dataset as _Base
except ImportError:  # pragma: no cover - depends on the environment
    torch = None
    _Base = object


def exports(root: Path) -> List[Path]:
    """The `.npz` exports under `root` (a batch output folder or its `items/`), by name;
    half-written ones are hidden files and never listed."""
    items = root / "items" if (root / "items").is_dir() else root
    return sorted(items.glob("*.npz"))


def pipelines(path: Path) -> List[str]:
    """The pipelines of one export (`vcs_hcd`, `srs_euclidean`, ...); not the item's `truth`."""
    with np.load(path) as z:
        names = {k.split("/")[0] for k in z.files if k.endswith("/vertex_saliency")}
        return sorted(names - {"truth"})


def folds(root: Path) -> Dict[str, int]:
    """The fold of each item from `root/folds.json` (written by `meshgaze study downstream`)."""
    path = root / "folds.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no folds (run `meshgaze study downstream` on {root})")
    with open(path, encoding="utf-8") as f:
        return {name: int(k) for name, k in json.load(f)["items"]}


class SaliencyDataset(_Base):  # type: ignore[misc, valid-type]
    """One item per mesh: its geometry and the ground truth of one pipeline.

    ``pipeline`` picks the maps (default: the first pipeline of the first export);
    ``per_subject`` adds the per-subject maps as a ``(S, V)`` array under ``subjects`` with
    their names under ``subject_names``; ``fold`` and ``split`` keep the items of one side of
    fold ``fold`` of ``folds.json`` (``test``: the items it holds out).
    """

    def __init__(self, root: str | Path, pipeline: Optional[str] = None, per_subject: bool = False,
                 fold: Optional[int] = None, split: str = "train"):
        self.paths = exports(Path(root))
        if fold is not None:
            if split not in ("train", "test"):
                raise ValueError(f"split must be 'train' or 'test', not {split!r}")
            of = folds(Path(root))
            self.paths = [p for p in self.paths if p.stem in of and (of[p.stem] == fold) == (split == "test")]
        if not self.paths:
            raise FileNotFoundError(f"{root}: no .npz exports (expected OUT/items/<item>.npz)")
        known = pipelines(self.paths[0])
        self.pipeline = pipeline or known[0]
        if self.pipeline not in known:
            raise KeyError(f"{self.paths[0]}: no pipeline {self.pipeline!r}; it has {', '.join(known)}")
        self.per_subject = per_subject

    def __len__(self) -> int:
        return len(self.paths)

    def __getitem__(self, i: int) -> Dict[str, Any]:
        path = self.paths[i]
        p = self.pipeline
        with np.load(path) as z:
            item: Dict[str, Any] = {
                "name": path.stem,
                "vertices": z["vertices"],
                "faces": z["faces"].astype(np.int64),
                "vertex_saliency": z[f"{p}/vertex_saliency"],
                "face_saliency": z[f"{p}/face_saliency"],
            }
            if "truth/vertex_saliency" in z.files:
                item["truth"] = z["truth/vertex_saliency"]
            if self.per_subject:
                prefix = f"{p}/subjects/"
                names = sorted(k[len(prefix):] for k in z.files if k.startswith(prefix))
                item["subject_names"] = names
                item["subjects"] = (
                    np.stack([z[prefix + n] for n in names])
                    if names
                    else np.zeros((0, len(item["vertices"])), np.float32)
                )
        if torch is not None:
            item = {k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in item.items()}
        return item


def main(argv: Optional[List[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="a batch output folder")
    ap.add_argument("--pipeline", help="which pipeline's maps (default: the first)")
    ap.add_argument("--per-subject", action="store_true")
    ap.add_argument("--fold", type=int, help="keep one side of this fold of folds.json")
    ap.add_argument("--split", choices=("train", "test"), default="train")
    args = ap.parse_args(argv)
    ds = SaliencyDataset(args.root, args.pipeline, args.per_subject, args.fold, args.split)
    print(f"{len(ds)} items, pipeline {ds.pipeline}, torch {'yes' if torch else 'no'}")
    for item in ds:
        extra = f", {len(item['subject_names'])} subjects" if args.per_subject else ""
        print(f"{item['name']}: {len(item['vertices'])} vertices, {len(item['faces'])} faces, "
              f"peak saliency {float(item['vertex_saliency'].max()):.3f}{extra}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

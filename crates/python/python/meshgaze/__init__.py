"""meshgaze from Python: VR eye tracking to 3D mesh saliency ground truth.

The functions here call the same Rust crates as the ``meshgaze`` command line, so the same
inputs and seed give bit-identical arrays. Heavy calls release the GIL; errors are
:class:`MeshgazeError` subclasses carrying the library's message.

>>> import meshgaze as mg
>>> mesh = mg.load_mesh("bunny.ply")
>>> sim = mg.simulate(mesh, observers=4, duration_s=5.0, seed=1)
>>> hits = mg.sample(mesh, sim.recording, scene=sim.scene, strategy="vcs", seed=0)
>>> gt = mg.diffuse(mesh, hits, method="hcd", hcd_mode="heat")
>>> gt.vertex_saliency.shape == (mesh.vertex_count,)
True

The method is *Robust Mesh Saliency Ground Truth Acquisition in VR via View Cone Sampling and
Manifold Diffusion* (Zheng et al., arXiv 2601.02721).
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, Optional, Union

from meshgaze import _meshgaze
from meshgaze._meshgaze import (
    BatchError,
    GroundTruth,
    Hits,
    InputError,
    Mesh,
    MeshError,
    MeshgazeError,
    MetricsError,
    ParameterError,
    Recording,
    RecordingError,
    Scene,
    SceneError,
    Simulation,
    SimulationError,
    load_mesh,
    read_recording,
)
from meshgaze.params import (
    DiffusionParams,
    MapParams,
    MetricsParams,
    SamplingParams,
    SimulatorParams,
)

__version__: str = _meshgaze.__version__

PathLike = Union[str, "os.PathLike[str]"]

#: View-cone parameters that SRS (one ray along the gaze) would ignore.
_CONE = ("rays_per_sample", "view_cone_deg", "sigma_deg", "spread")
#: Parameters only HCD uses, and the one of each HCD mode.
_HCD = ("hcd_mode", "merge_radius_sigmas", "heat_steps")
_KERNEL = ("sigma", "cutoff_sigmas")


def _scene(scene: Union[None, PathLike, Scene]) -> Optional[Scene]:
    if scene is None or isinstance(scene, Scene):
        return scene
    return Scene.load(os.fspath(scene))


def _ignored(names: Any, why: str) -> None:
    """Refuses parameters the chosen method would ignore, as the CLI refuses such flags."""
    if names:
        raise ParameterError(f"{', '.join(names)} would be ignored: {why}")


def sample(
    mesh: Mesh,
    recording: Recording,
    scene: Union[None, PathLike, Scene] = None,
    strategy: str = "vcs",
    seed: int = 0,
    *,
    stimulus: Optional[str] = None,
    **params: Any,
) -> Hits:
    """Casts ``recording`` against ``mesh`` and counts the kept hits per face (Eqs. 1-5, 8),
    as ``meshgaze sample``.

    ``scene`` is a :class:`Scene`, the path of a scene TOML, or ``None`` (the mesh in world
    space as stored). ``stimulus`` picks one stimulus of a session recording. Other keywords
    are :class:`SamplingParams` fields (``rays_per_sample``, ``view_cone_deg``, ``sigma_deg``,
    ``spread``, ``grazing_threshold``, ``two_sided``). The mesh's BVH is built on its first
    cast and reused by later ones.
    """
    if strategy == "srs":
        _ignored(
            [k for k in _CONE if k in params],
            "strategy='srs' casts one ray per sample, along the gaze",
        )
    p = SamplingParams.build(strategy=strategy, seed=seed, **params)
    return _meshgaze.sample(mesh, recording, _scene(scene), p.to_json(), stimulus)


def diffuse(
    mesh: Mesh,
    hits: Any,
    method: str = "hcd",
    *,
    subject: Optional[str] = None,
    **params: Any,
) -> GroundTruth:
    """The ground truth of per-face hits (Eqs. 9-11), as ``meshgaze diffuse``.

    ``hits`` is a :class:`Hits` (its ``face_hits``, or with ``subject`` that subject's) or a
    1-D array with one finite, non-negative value per face of any integer or float dtype.
    Keywords are :class:`DiffusionParams` fields (``hcd_mode``, ``sigma``, ``cutoff_sigmas``,
    ``merge_radius_sigmas``, ``heat_steps``) and :class:`MapParams` fields
    (``smoothing_lambda``, ``smoothing_iterations``, ``gamma``, ``colormap``).
    """
    if isinstance(hits, Hits):
        if subject is None:
            values = hits.face_hits
        else:
            by = hits.by_subject
            if subject not in by:
                raise InputError(
                    f"no subject {subject!r}; the subjects are {', '.join(by)}"
                )
            values = by[subject]
    elif subject is not None:
        raise InputError("subject= picks one subject of a Hits, but hits is an array")
    else:
        values = hits
    if method == "direct":
        _ignored([k for k in _KERNEL + _HCD if k in params], "method='direct' has no kernel")
    elif method == "euclidean":
        _ignored(
            [k for k in _HCD if k in params],
            "these set how HCD evaluates its kernel, and method='euclidean' is not HCD",
        )
    elif params.get("hcd_mode") == "heat" and "merge_radius_sigmas" in params:
        _ignored(["merge_radius_sigmas"], "it clusters the geodesic searches, and hcd_mode='heat' has none")
    elif params.get("hcd_mode", "geodesic") == "geodesic" and "heat_steps" in params:
        _ignored(["heat_steps"], "it sets the heat method's solves, and the HCD mode is geodesic")
    map_names = set(MapParams.__dataclass_fields__)
    d = DiffusionParams.build(
        method=method, **{k: v for k, v in params.items() if k not in map_names}
    )
    m = MapParams.build(**{k: v for k, v in params.items() if k in map_names})
    return _meshgaze.diffuse(mesh, values, d.to_json(), m.to_json())


def evaluate(
    pred: Any,
    truth: Any,
    *,
    fixations: Any = None,
    negatives: Any = None,
    mask: Any = None,
    **params: Any,
) -> Dict[str, Any]:
    """Every saliency metric (CC, KL, SIM, SE, NSS, AUC-Judd, AUC-Borji, shuffled AUC) of
    ``pred`` against ``truth``, maps of equal length, as ``meshgaze eval``.

    ``fixations`` are the fixated indices (derived from the truth when ``None``, and the rule
    used is returned as ``fixation_rule``); ``negatives`` other meshes' fixations for the
    shuffled AUC; ``mask`` the locations to evaluate. Keywords are :class:`MetricsParams`
    fields. Returns the scores as a dict (the ``scores`` of ``metrics.json``).
    """
    p = MetricsParams.build(**params)
    out = json.loads(_meshgaze.evaluate(pred, truth, p.to_json(), fixations, negatives, mask))
    scores: Dict[str, Any] = out["scores"]
    scores["fixation_rule"] = out["fixation_rule"]
    return scores


def simulate(mesh: Mesh, truth: Any = None, **params: Any) -> Simulation:
    """Seeded simulated observers looking at ``mesh`` on a turntable, as ``meshgaze
    simulate``: the recording and scene to cast, the truth used and every fixation.

    ``truth`` is one non-negative value per vertex (or per face), or ``None`` for the
    built-in hotspots. Keywords are :class:`SimulatorParams` fields (``observers``,
    ``duration_s``, ``rate_hz``, ``turntable_deg_s``, ``tracker_noise_deg``, ``seed``, ...).
    """
    p = SimulatorParams.build(**params)
    return _meshgaze.simulate(mesh, p.to_json(), truth)


def predict(
    mesh: Mesh,
    method: str = "lee2005",
    *,
    epsilon: float = 0.003,
    scales: Any = (2, 3, 4, 5, 6),
    model: Optional[Union[str, "os.PathLike[str]"]] = None,
    seed: int = 0,
) -> Any:
    """A classic saliency predictor's per-vertex map in [0, 1] (``(V,)`` float32), scored
    against a ground truth like any ``vertex_saliency``: ``lee2005`` (Lee, Varshney and Jacobs
    2005: mean curvature, center-surround at scales ``i * epsilon`` of the bounding-box
    diagonal for ``i`` in ``scales``), ``curvature`` (smoothed absolute mean curvature at 3
    ``epsilon``) or ``uniform`` (ones, the floor). With ``model``, a network trained by
    ``meshgaze study downstream`` (its ``models/*.safetensors``) predicts instead, from surface
    points drawn with ``seed``."""
    if model is not None:
        return _meshgaze.predict_model(mesh, os.fspath(model), int(seed))
    params = json.dumps({"epsilon": epsilon, "scales": [int(s) for s in scales]})
    return _meshgaze.predict(mesh, method, params)


def defaults() -> Dict[str, Dict[str, Any]]:
    """The library's default of every parameter set, as the Rust crates define them."""
    return json.loads(_meshgaze.defaults())


__all__ = [
    "BatchError",
    "DiffusionParams",
    "GroundTruth",
    "Hits",
    "InputError",
    "MapParams",
    "Mesh",
    "MeshError",
    "MeshgazeError",
    "MetricsError",
    "MetricsParams",
    "ParameterError",
    "Recording",
    "RecordingError",
    "SamplingParams",
    "Scene",
    "SceneError",
    "Simulation",
    "SimulationError",
    "SimulatorParams",
    "defaults",
    "diffuse",
    "evaluate",
    "load_mesh",
    "predict",
    "read_recording",
    "sample",
    "simulate",
]

"""The multi-person perception chain of the MHRI seed (``../shared/seeds/002_4aff0bbf65384545.txt`` §3.3-3.5)
on one frame: CNN -> priority-redundancy association -> action recognition -> skeleton tracker -> operators.

:class:`PerceptionChain` ``.step(image (C, H, W), K)`` runs, timing each stage (milliseconds, wall clock):

1. ``cnn``: the bottom-up 3D pose CNN (§3.3.1) gives heatmaps, PAFs and location maps. From an ONNX file of
   :func:`hriml.runtime.export_pose3d.export_pose3d` on ONNX Runtime (``threads`` intra-op threads, one
   inter-op thread) or a :class:`~hriml.models.pose3d.Pose3DNet` on PyTorch (the process's torch threads).
   ``maps="ground_truth"`` is an **oracle**: the CNN is replaced by
   :func:`hriml.data.pose3d_targets.encode_targets` of the rendered truth (``step(..., truth=render(...))``),
   the maps a perfect network would give. Comparing a run on the CNN with a run on the oracle isolates the
   CNN's share of the error and of the latency; everything after the maps is the same code. In oracle mode
   the ``cnn`` time is the encoding's time, not a network's.
2. ``association``: Algorithm 1 (:func:`hriml.perception.pose3d_inference.associate`, depth priority, Eq. 7),
   then a bone-length check (our addition, not the seed's): walking out from the root, a joint whose bone to
   its parent is longer than ``max_bone_m`` (0.8 m; the longest bone of the synthetic subjects, neck-pelvis,
   is under 0.6 m), and everything below it, is dropped (NaN, not detected). Algorithm 1 can link a person
   whose joint is hidden to another person's free peak far away when the PAF line integral over the long
   segment exceeds ``paf_min``; without the check that limb would be a phantom obstacle for the robot and
   break the tracker's Eq. 9 cost.
3. ``action``: Eq. 8, the action classifier on each person's 2D joints -> a label of
   :data:`hriml.data.actions.ACTIONS` (``-1`` unknown); skipped (about 0 ms, every label ``-1``) without one.
   With ``fill_2d=True`` (default; our choice) a joint the heatmaps did not detect enters as the projection
   ``K X`` of its 3D estimate (Algorithm 1 reads occluded joints from the base pose or the limb, §3.3.3):
   the classifier normalises by the neck and the pelvis and cannot classify a person whose pelvis is hidden
   (a person standing behind another), which would keep an occluded operator from registering.
   ``fill_2d=False``: the detected joints only (NaN elsewhere), as the seed's Eq. 8 reads.
4. ``tracker``: Algorithm 2 (:class:`hriml.perception.skeleton_tracker.SkeletonTracker`, Eq. 9) on the 3D
   joints (camera frame) -> an id per person, stable over frames.
5. Operator identification (§3.4): a person whose tracker id is seen in T-Pose becomes an operator while fewer
   than ``n_operators`` (preset) are known; the T-pose counts once, an operator stays one. The rule is
   :func:`hriml.perception.operators.identify_operators`, applied frame by frame: the known operators enter
   as a first frame of T-poses, then the current frame (the same result as scanning the whole history).
   Its time is part of ``tracker``.

``total`` is the whole ``step`` (checks included). Bad input (not a ``(C, H, W)`` finite array of the
network's channel count, a ``K`` that is not 3 x 3, no truth in oracle mode) raises ``ValueError`` naming
the input; a frame without a person gives an empty, well-formed :class:`ChainResult`.

Hand-written: the glue and the timing; every stage is a part listed above (ONNX Runtime / PyTorch for the CNN).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hriml.data.action_features import ACTIONS
from hriml.data.pose3d_targets import encode_targets
from hriml.onnx_sessions import open_session
from hriml.perception.operators import identify_operators, load_action_classifier
from hriml.perception.pose3d_inference import associate
from hriml.perception.skeleton_tracker import SkeletonTracker
from hriml.skeleton import PANOPTIC15

__all__ = ["PerceptionChain", "ChainResult", "STAGES", "MAPS"]

STAGES = ("cnn", "association", "action", "tracker", "total")
MAPS = ("cnn", "ground_truth")
_N = 15  # PANOPTIC15


@dataclass
class ChainResult:
    """One frame through the chain: ``P`` people, near to far (Algorithm 1's priority order).

    ``ids (P,)`` int64 tracker ids; ``joints_3d (P, 15, 3)`` camera frame (metres, ``PANOPTIC15``);
    ``joints_2d (P, 15, 2)`` pixels (NaN where not detected); ``detected (P, 15)`` bool; ``actions (P,)`` int64
    (index into ``ACTIONS``, ``-1`` unknown or no classifier); ``operators (P,)`` bool; ``timings`` ms per
    stage (:data:`STAGES`).
    """

    ids: np.ndarray
    joints_3d: np.ndarray
    joints_2d: np.ndarray
    detected: np.ndarray
    actions: np.ndarray
    operators: np.ndarray
    timings: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.ids)

    @property
    def action_names(self) -> list[str | None]:
        return [ACTIONS[a] if 0 <= a < len(ACTIONS) else None for a in self.actions.tolist()]


class _OrtCNN:
    def __init__(self, path: Path, threads: int | None, providers=None):
        self.session = open_session(path, int(threads) if threads else None, providers, "3D pose CNN ONNX file")
        names = [o.name for o in self.session.get_outputs()]
        inp = self.session.get_inputs()[0].name
        if names[:3] != ["heatmaps", "pafs", "locmaps"] or inp != "image":
            raise ValueError(f"pose3d_model={path}: expected an ONNX file of hriml-export's 3D pose CNN (input "
                             f"'image', outputs heatmaps, pafs, locmaps), got input {inp!r}, outputs {names}")
        c = self.session.get_inputs()[0].shape[1]
        self.channels = c if isinstance(c, int) else None

    def __call__(self, image: np.ndarray):
        h, p, m = self.session.run(None, {"image": image[None]})
        return h[0], p[0], m[0]


class _TorchCNN:
    def __init__(self, net):
        self.net = net.eval()
        self.channels = int(net.backbone.stem[0].in_channels)

    def __call__(self, image: np.ndarray):
        import torch  # the PyTorch path only: the ONNX chain and the oracle run without torch

        with torch.no_grad():
            o = self.net.predict(torch.from_numpy(image[None]))
        return tuple(o[k][0].numpy() for k in ("heatmaps", "pafs", "locmaps"))


class PerceptionChain:
    """CNN -> association -> actions -> tracker -> operators on one frame (see the module docstring).

    ``cnn``: a path to an ``.onnx`` file (ONNX Runtime) or a ``Pose3DNet``; ``None`` only with
    ``maps="ground_truth"``. ``action``: a path to ``train_action``'s ``.pt`` or to its ONNX export
    (``load_action_classifier``), an
    object with ``predict(pixels (P, 15, 2)) -> labels (P,)``, or ``None`` (no action stage, no operators).
    ``tracker``: a :class:`SkeletonTracker` (default ``SkeletonTracker()``). ``n_operators``: the preset
    operator count. ``channels``: the image channels expected (default: the network's, else 2: depth,
    thermal). ``alpha_d``, ``paf_min``, ``order``: Algorithm 1's parameters. ``max_bone_m``: the bone-length
    check (``None``: off); ``fill_2d``: the action input (both in the module docstring). ``providers``: ONNX
    Runtime's execution providers for the ``.onnx`` CNN and action classifier (``None``: the CPU).
    """

    def __init__(self, cnn=None, action=None, tracker: SkeletonTracker | None = None, maps: str = "cnn",
                 n_operators: int = 0, threads: int | None = 1, alpha_d: float = 0.3, paf_min: float = 0.05,
                 order: str = "depth", channels: int | None = None, stride: int = 8, fill_2d: bool = True,
                 max_bone_m: float | None = 0.8, providers=None):
        if maps not in MAPS:
            raise ValueError(f"PerceptionChain: maps must be one of {list(MAPS)}, got {maps!r}")
        if int(n_operators) != n_operators or n_operators < 0:
            raise ValueError(f"PerceptionChain: n_operators must be an integer >= 0, got {n_operators!r}")
        self.maps = maps
        self.cnn = None
        if cnn is not None:
            if isinstance(cnn, (str, Path)):
                path = Path(cnn)
                if path.suffix != ".onnx":
                    raise ValueError(f"PerceptionChain: cnn={path}: expected an .onnx file of hriml-export (or pass "
                                     "a Pose3DNet; a .ckpt loads with hriml.training.pose3d_module.load_pose3d_net)")
                if not path.is_file():
                    raise FileNotFoundError(f"PerceptionChain: cnn={path}: no such file")
                self.cnn = _OrtCNN(path, threads, providers)
            elif hasattr(cnn, "predict") and hasattr(cnn, "backbone"):
                self.cnn = _TorchCNN(cnn)
            else:
                raise ValueError(f"PerceptionChain: cnn must be an .onnx path or a Pose3DNet, got {type(cnn).__name__}")
        elif maps == "cnn":
            raise ValueError("PerceptionChain: maps='cnn' needs a cnn (an .onnx path or a Pose3DNet); "
                             "or use maps='ground_truth' (the oracle)")
        if isinstance(action, (str, Path)):
            action = load_action_classifier(action, providers=providers)
        if action is not None and not callable(getattr(action, "predict", None)):
            raise ValueError(f"PerceptionChain: action must be a .pt path or have predict(), got "
                             f"{type(action).__name__}")
        self.action = action
        self.tracker = tracker if tracker is not None else SkeletonTracker(n_joints=_N)
        self.n_operators = int(n_operators)
        net_c = self.cnn.channels if self.cnn is not None else None
        if channels is not None and net_c is not None and int(channels) != net_c:
            raise ValueError(f"PerceptionChain: channels={channels} but the network takes {net_c}")
        self.channels = int(channels) if channels is not None else (net_c or 2)
        self.alpha_d, self.paf_min, self.order, self.stride = float(alpha_d), float(paf_min), order, int(stride)
        self.fill_2d = bool(fill_2d)
        if max_bone_m is not None and not max_bone_m > 0:
            raise ValueError(f"PerceptionChain: max_bone_m must be a positive length (m) or None, got {max_bone_m!r}")
        self.max_bone_m = None if max_bone_m is None else float(max_bone_m)
        self._parents = PANOPTIC15.parents  # parents precede their children (topological order)
        self.operator_ids: set[int] = set()

    def reset(self) -> None:
        """Forget the tracks and the operators (a new session)."""
        self.tracker.reset()
        self.operator_ids = set()

    # ------------------------------------------------------------------------------------------ checks
    def _check(self, image, K) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(image, dtype=np.float32)
        if x.ndim != 3 or x.shape[0] != self.channels or min(x.shape[1:]) < 8:
            raise ValueError(f"PerceptionChain.step: image must be ({self.channels}, H, W) (depth, thermal) with H, W "
                             f">= 8, got shape {x.shape}")
        if not np.isfinite(x).all():
            raise ValueError("PerceptionChain.step: image has NaN or infinite pixels (expected finite depth, thermal)")
        Km = np.asarray(K, dtype=np.float64)
        if Km.shape != (3, 3) or not np.isfinite(Km).all() or Km[0, 0] <= 0 or Km[1, 1] <= 0:
            raise ValueError(f"PerceptionChain.step: K must be a 3 x 3 camera matrix (fx, fy > 0), got {Km.shape}")
        return np.ascontiguousarray(x), Km

    def _oracle_maps(self, truth, H: int, W: int):
        from hriml.models.pose3d import Pose3DNet, limbs_of  # pulls torch: the oracle's map grid, not its weights

        if truth is None or not all(k in truth for k in ("joints_2d", "joints_3d", "visible")):
            raise ValueError("PerceptionChain.step: maps='ground_truth' needs truth= the rendered frame (a dict "
                             "with joints_2d, joints_3d, visible, as hriml.data.scenes.render returns)")
        t = encode_targets(truth["joints_2d"], truth["joints_3d"], truth["visible"], limbs_of(),
                           Pose3DNet.map_size(H, W), stride=self.stride)
        return t["heatmaps"], t["pafs"], t["locmaps"]

    # ------------------------------------------------------------------------------------------ the chain
    def step(self, image, K, truth: dict | None = None) -> ChainResult:
        """One frame (see the module docstring); ``truth``: the rendered frame, needed for ``maps="ground_truth"``."""
        t0 = time.perf_counter()
        x, Km = self._check(image, K)
        ms = {}
        t = time.perf_counter()
        if self.maps == "ground_truth":
            heat, paf, loc = self._oracle_maps(truth, *x.shape[1:])
        else:
            heat, paf, loc = self.cnn(x)
        ms["cnn"] = 1e3 * (time.perf_counter() - t)
        t = time.perf_counter()
        people = associate(heat, paf, loc, Km, stride=self.stride, alpha_d=self.alpha_d, paf_min=self.paf_min,
                           order=self.order)
        P = len(people)
        j3 = np.array([p.joints_3d for p in people], dtype=np.float64).reshape(P, _N, 3)
        j2 = np.array([p.joints_2d for p in people], dtype=np.float64).reshape(P, _N, 2)
        det = np.array([p.detected for p in people], dtype=bool).reshape(P, _N)
        if self.max_bone_m is not None and P:
            self._drop_long_bones(j3, j2, det)
        ms["association"] = 1e3 * (time.perf_counter() - t)  # Algorithm 1 and the bone-length check
        t = time.perf_counter()
        actions = np.full(P, -1, dtype=np.int64)
        if self.action is not None and P:
            x2 = j2
            if self.fill_2d:  # undetected joints: the projection of their 3D estimate
                with np.errstate(invalid="ignore", divide="ignore"):
                    uvw = j3 @ Km.T
                    proj = uvw[..., :2] / uvw[..., 2:3]
                ok = np.isfinite(proj).all(-1) & (j3[..., 2] > 0)
                x2 = np.where(det[..., None], j2, np.where(ok[..., None], proj, np.nan))
            actions = np.asarray(self.action.predict(x2.astype(np.float32)), dtype=np.int64).reshape(P)
        ms["action"] = 1e3 * (time.perf_counter() - t)
        t = time.perf_counter()
        ids = self.tracker.update(j3)
        operators = self._operators(ids, actions)
        ms["tracker"] = 1e3 * (time.perf_counter() - t)
        ms["total"] = 1e3 * (time.perf_counter() - t0)
        return ChainResult(ids, j3, j2, det, actions, operators, ms)

    def _drop_long_bones(self, j3: np.ndarray, j2: np.ndarray, det: np.ndarray) -> None:
        """In place: NaN (and not detected) for joints beyond a bone longer than ``max_bone_m`` (module doc)."""
        bad = np.zeros(j3.shape[:2], dtype=bool)
        for j, par in enumerate(self._parents):
            if par < 0:
                continue
            with np.errstate(invalid="ignore"):
                long = ~(np.linalg.norm(j3[:, j] - j3[:, par], axis=-1) <= self.max_bone_m)  # NaN counts as long
            bad[:, j] = bad[:, par] | long
        j3[bad] = np.nan
        j2[bad] = np.nan
        det[bad] = False

    def _operators(self, ids: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """§3.4 on the tracker ids: ``identify_operators`` over (known operators, this frame); see the module doc."""
        if self.n_operators and len(self.operator_ids) < self.n_operators and self.action is not None:
            frame = {int(i): int(a) for i, a in zip(ids.tolist(), actions.tolist()) if i >= 0}
            known = {i: "T-Pose" for i in sorted(self.operator_ids)}
            self.operator_ids = set(identify_operators([known, frame], self.n_operators))
        return np.array([int(i) in self.operator_ids for i in ids.tolist()], dtype=bool)

"""LightningDataModule for pose forecasting: sources -> resampling -> layout -> windows -> loaders.

Sources:
- ``synthetic`` (the embedded default): the INHARD-like generator of ``hriml.data.synthetic``, split by subject.
- ``bvh``: a user's BVH files (``paths``) read with a joint map (``cmu``, ``cc_base``, ``pymo``, ``inhard``, ``auto``).
- ``csv``: a user's CSV files of timestamped joint columns (``<joint>_x, <joint>_y, <joint>_z``), in ``units``
  (default ``m``) with timestamps in ``time_units`` (default ``s``); a file is split at gaps longer than
  ``max_gap_s`` (default 1 s) into segments (``hriml.data.csv_loader.load_csv_segments``), so no window spans one.
- ``rosbag``: a skeleton topic (``geometry_msgs/msg/PoseArray``, ``topics.poses``) of a ROS 2 / ROS 1 recording
  (``path``), read by ``hriml.data.rosbag`` as the CSV loader reads rows (``data=rosbag``,
  :class:`hriml.data.rosbag_datamodule.RosbagDataModule`); test data, as ``bvh`` and ``csv`` files.
- ``inhard``: a downloaded copy of INHARD (``root``): its BVH files, Perception Neuron joint map, split by
  participant (``P01``... in the file names).
- ``cmu``: a folder (``root``) of CMU Graphics Lab motion capture: ``asfamc/<subject>/<subject>.asf`` + ``*.amc``
  (``hriml.data.asf_amc``, 120 FPS) and, with ``include_bvh`` (default true), BVH files of other trials
  (``joint_map``, ``auto`` detects CC_Base); a trial is read once (its AMC when both exist). Split by trial
  (``val_trials``/``test_trials``, ``"03_01"``) or by subject (``val_subjects``/``test_subjects``, ``"03"``), never
  by window; with none of the four keys set, the longest trial is test and the second longest val.
For ``bvh`` and ``csv`` every file is a test sequence (evaluation); to train on them, set ``val_files`` and
``test_files`` to the names (stems) held out. ``check_units`` (``bvh``, ``csv``, ``inhard``; default true): the
loaders refuse an implausible body size or frame rate (``hriml.data.plausibility``), naming the option to fix.

``train_phases`` (any source; default 1): the training split is resampled at that many evenly spaced start times
(:func:`_phases`), so a 120 FPS capture gives up to 8 different 15 FPS training sequences; val and test keep one.

``observed`` (any source; default ``None`` = off): after resampling and layout conversion, the chosen splits'
sequences are replayed through the simulated thermal + depth rig (``hriml.data.observed``), and their windows
become ``(rig-observed past, clean future)``: "train on what the robot sees". Keys: ``splits`` (default
``[train, val, test]``), ``distance_m`` (default ``[1.2, 1.6]``), ``seed`` (default 0), ``rig`` (the keys of a
scenario's ``rig:`` block; default ``conf/scenario/hand_following.yaml``'s).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader

from hriml.checks import finite_number, whole_number
from hriml.data.asf_amc import load_cmu_folder
from hriml.data.bvh import load_bvh
from hriml.data.csv_loader import load_csv_segments
from hriml.data.observed import observe_splits, observed_options
from hriml.data.plausibility import DEFAULT_MAX_GAP_S
from hriml.data.resumable import ResumableLoader
from hriml.data.rosbag import bag_sequences
from hriml.data.sequence import MotionSequence, resample
from hriml.data.synthetic import generate_dataset, split_by_subject
from hriml.data.windows import WindowDataset, frames_for

__all__ = ["ForecastDataModule", "load_sources"]


def _expand(paths: Sequence[str] | str, suffixes: tuple[str, ...]) -> list[Path]:
    if isinstance(paths, (str, Path)):
        paths = [paths]
    out: list[Path] = []
    for p in paths:
        p = Path(str(p)).expanduser()
        if p.is_dir():
            found = sorted(f for f in p.rglob("*") if f.suffix.lower() in suffixes)
            if not found:
                raise FileNotFoundError(f"data.paths: folder {p} holds no {'/'.join(suffixes)} file")
            out += found
        elif p.exists():
            out.append(p)
        else:
            raise FileNotFoundError(f"data.paths: {p} does not exist")
    if not out:
        raise ValueError("data.paths is empty: give one or more files or folders")
    return out


def load_sources(cfg: dict) -> dict[str, list[MotionSequence]]:
    """Load ``train``/``val``/``test`` sequences at the model's rate and layout from a data config dict; with
    ``cfg["observed"]`` set, the chosen splits' sequences carry the rig's view in ``meta["observed"]``."""
    source, fps, layout = cfg["source"], float(cfg["fps"]), cfg["layout"]
    observed = observed_options(cfg.get("observed"))  # checked before the (slow) loading
    if source == "mixed":
        return _mixed_splits(cfg)
    if source == "synthetic":
        syn = cfg.get("synthetic", {}) or {}
        seqs = generate_dataset(
            n_subjects=int(syn.get("n_subjects", 16)),
            sequences_per_subject=int(syn.get("sequences_per_subject", 6)),
            duration_s=float(syn.get("duration_s", 40.0)),
            fps=float(syn.get("generate_fps", 120.0)),
            seed=int(syn.get("seed", 0)),
        )
        splits = split_by_subject(
            seqs, val_subjects=tuple(syn.get("val_subjects", ("S13", "S14"))),
            test_subjects=tuple(syn.get("test_subjects", ("S15", "S16"))),
        )
    elif source in ("bvh", "inhard"):
        if source == "inhard":
            root = cfg.get("root")
            if not root or not Path(str(root)).is_dir():
                raise FileNotFoundError(
                    f"data.root={root!r}: point it at a downloaded copy of INHARD (see data/README.md)"
                )
            files = _expand([root], (".bvh",))
        else:
            files = _expand(cfg.get("paths") or [], (".bvh",))
        seqs = [load_bvh(f, joint_map=cfg.get("joint_map", "auto"), layout=layout, scale=cfg.get("scale"),
                         check_units=bool(cfg.get("check_units", True))) for f in files]
        for s, f in zip(seqs, files):
            m = re.search(r"P(\d+)", f.stem)
            s.subject = s.subject or (f"P{int(m.group(1)):02d}" if m and source == "inhard" else f.stem)
        splits = _split_files(seqs, files, cfg)
    elif source == "cmu":
        root = cfg.get("root")
        if not root or not Path(str(root)).is_dir():
            raise FileNotFoundError(
                f"data.root={root!r}: point it at a folder of CMU mocap (asfamc/<subject>/*.asf, *.amc)"
            )
        seqs = load_cmu_folder(
            root, layout=layout, include_bvh=bool(cfg.get("include_bvh", True)),
            bvh_joint_map=cfg.get("joint_map", "auto"), check_units=bool(cfg.get("check_units", True)),
        )
        splits = _split_cmu(seqs, cfg, root)
    elif source == "csv":
        seqs, files = _load_csv_files(_expand(cfg.get("paths") or [], (".csv",)), layout, cfg)
        splits = _split_files(seqs, files, cfg)
    elif source == "rosbag":  # a skeleton topic of a ROS 2 / ROS 1 recording (hriml.data.rosbag)
        seqs = bag_sequences(cfg)
        splits = _split_files(seqs, [Path(s.source) for s in seqs], cfg)
    else:
        raise ValueError(f"data.source={source!r}: expected synthetic, bvh, csv, rosbag, inhard, cmu or mixed")
    phases = {k: cfg.get("train_phases", 1) if k == "train" else 1 for k in splits}
    splits = {k: [r.to_layout(layout) for s in v for r in _phases(s, fps, phases[k])] for k, v in splits.items()}
    if observed is not None:
        splits = observe_splits(splits, observed["rig"], observed["splits"], observed["seed"], observed["distance_m"])
    return splits


def _phases(seq: MotionSequence, fps: float, phases) -> list[MotionSequence]:
    """``seq`` resampled to ``fps`` at ``phases`` evenly spaced start times in ``[0, 1 / fps)``: a 120 FPS
    capture read at 15 FPS holds 8 different 15 FPS sequences, and ``train_phases: 8`` trains on all of them
    (more distinct windows from the same motion; validation and test keep the one phase starting at 0)."""
    n = whole_number("data.train_phases", phases, 1)
    return [resample(seq, fps, start_s=p / (n * fps)) for p in range(n) if p / (n * fps) < max(seq.duration, 1e-9)]


def _mixed_splits(cfg: dict) -> dict[str, list[MotionSequence]]:
    """``data=mixed``: training sequences of the synthetic generator and of CMU (``meta["origin"]`` says which);
    validation and test are CMU's only, so the best checkpoint and the score are on real motion."""
    syn = load_sources({**cfg, "source": "synthetic"})
    real = load_sources({**cfg, "source": "cmu"})
    for origin, splits in (("synthetic", syn), ("real", real)):
        for seqs in splits.values():
            for s in seqs:
                s.meta = {**(s.meta if isinstance(s.meta, dict) else {}), "origin": origin}
    return {"train": syn["train"] + real["train"], "val": real["val"], "test": real["test"]}


def _load_csv_files(files: list[Path], layout: str, cfg: dict) -> tuple[list[MotionSequence], list[Path]]:
    """Every segment of every CSV file (split at gaps of more than ``max_gap_s``), and the file of each."""
    seqs, owners = [], []
    for f in files:
        for s in load_csv_segments(
            f, layout=layout, time_column=cfg.get("time_column", "timestamp"), units=cfg.get("units", "m"),
            time_units=cfg.get("time_units", "s"), max_gap_s=cfg.get("max_gap_s", DEFAULT_MAX_GAP_S),
            check_units=bool(cfg.get("check_units", True)),
        ):
            s.subject = s.subject or f.stem
            seqs.append(s)
            owners.append(f)
    return seqs, owners


def _split_files(seqs, files, cfg) -> dict[str, list[MotionSequence]]:
    """Split by subject (``val_subjects``/``test_subjects``) or by file stem; default: everything is test."""
    val, test = set(cfg.get("val_files") or []), set(cfg.get("test_files") or [])
    val |= set(cfg.get("val_subjects") or [])
    test |= set(cfg.get("test_subjects") or [])
    if not val and not test:
        return {"train": [], "val": [], "test": list(seqs)}
    out: dict[str, list] = {"train": [], "val": [], "test": []}
    for s, f in zip(seqs, files):
        in_test, in_val = f.stem in test or s.subject in test, f.stem in val or s.subject in val
        key = "test" if in_test else "val" if in_val else "train"
        out[key].append(s)
    return out


def _cmu_names(values, kind: str) -> set[str]:
    """Config trial (``"03_01"``) or subject (``"03"``, ``3``) names, normalised to CMU's two-digit spelling."""
    out = set()
    for v in values or []:
        text = str(v).strip()
        if kind == "subject" and re.fullmatch(r"\d+", text):
            out.add(f"{int(text):02d}")
            continue
        m = re.fullmatch(r"(\d+)_(\d+)", text) if kind == "trial" and isinstance(v, str) else None
        if not m:
            unquoted = kind == "trial" and not isinstance(v, str)
            hint = " (quote it: YAML reads 03_01 unquoted as a number)" if unquoted else ""
            want = "<subject>_<trial>, e.g. '03_01'" if kind == "trial" else "a subject number, e.g. '03'"
            raise ValueError(f"data.{kind} name {v!r}: expected {want}{hint}")
        out.add(f"{int(m.group(1)):02d}_{int(m.group(2)):02d}")
    return out


def _split_cmu(seqs: list[MotionSequence], cfg: dict, root) -> dict[str, list[MotionSequence]]:
    """Split CMU trials by trial or subject (never by window); see the module docstring for the default.
    A name that is not in the folder, or a split left empty, is a ``ValueError`` naming the folder."""
    trials = {s.meta["trial"]: s for s in seqs}
    subjects = {s.subject for s in seqs}
    held = {k: (_cmu_names(cfg.get(f"{k}_trials"), "trial"), _cmu_names(cfg.get(f"{k}_subjects"), "subject"))
            for k in ("val", "test")}
    if not any(t or s for t, s in held.values()):
        names = sorted(trials)
        if len(names) < 3:
            raise ValueError(f"data.root={root}: {len(names)} trial(s) {names}: the default split (one trial each for "
                             "val and test) needs at least 3; set val_trials/test_trials or val_subjects/test_subjects")
        longest = sorted(names, key=lambda n: (-trials[n].duration, n))
        held = {"val": ({longest[1]}, set()), "test": ({longest[0]}, set())}
    for k, (t, s) in held.items():
        unknown = sorted(t - set(trials)) + sorted(s - subjects)
        if unknown:
            raise ValueError(f"data.root={root}: {k} split names {unknown}, not in the folder; its trials are "
                             f"{sorted(trials)} (subjects {sorted(subjects)})")
    out: dict[str, list[MotionSequence]] = {"train": [], "val": [], "test": []}
    for name, s in sorted(trials.items()):
        key = next((k for k in ("test", "val") if name in held[k][0] or s.subject in held[k][1]), "train")
        out[key].append(s)
    empty = [k for k, v in out.items() if not v]
    if empty:
        raise ValueError(f"data.root={root}: the split leaves {empty} empty (trials {sorted(trials)}; val "
                         f"{sorted(set().union(*held['val']))}, test {sorted(set().union(*held['test']))})")
    return out


class ForecastDataModule(L.LightningDataModule):
    """Windows of ``past_s`` seconds in and ``future_s`` seconds out at ``fps`` (seed: 2 s, 1 s, 15 FPS).

    ``observed``: ``None`` (clean inputs) or the rig options of the module docstring; then the chosen splits'
    past windows are what the rig observes and :meth:`axis_scale` is measured on them.

    CSV options (``source="csv"``, see :func:`hriml.data.csv_loader.load_csv_segments`): ``units`` of the
    coordinates (``m``, ``cm``, ``mm``, ``in``), ``time_units`` of the timestamps (``s``, ``ms``, ``us``,
    ``ns``), ``max_gap_s`` (a longer step between timestamps starts a new segment; ``None``: never split).
    ``check_units`` (``bvh``, ``csv``, ``inhard``): refuse an implausible body size or frame rate.
    """

    def __init__(
        self,
        source: str = "synthetic",
        fps: float = 15.0,
        past_s: float = 2.0,
        future_s: float = 1.0,
        layout: str = "INHARD17",
        batch_size: int = 8,
        eval_batch_size: int = 256,
        train_stride: int = 1,
        eval_stride: int = 5,
        num_workers: int = 0,
        synthetic: dict | None = None,
        paths: Sequence[str] | None = None,
        root: str | None = None,
        joint_map: str = "auto",
        scale: float | None = None,
        time_column: str = "timestamp",
        units: str = "m",
        time_units: str = "s",
        max_gap_s: float | None = DEFAULT_MAX_GAP_S,
        check_units: bool = True,
        val_files: Sequence[str] | None = None,
        test_files: Sequence[str] | None = None,
        val_subjects: Sequence[str] | None = None,
        test_subjects: Sequence[str] | None = None,
        val_trials: Sequence[str] | None = None,
        test_trials: Sequence[str] | None = None,
        include_bvh: bool = True,
        real_share: float = 0.5,
        train_phases: int = 1,
        observed: dict | None = None,
    ):
        super().__init__()
        self.cfg = dict(
            source=source, fps=fps, layout=layout, synthetic=dict(synthetic or {}), paths=list(paths or []),
            root=root, joint_map=joint_map, scale=scale, time_column=time_column, units=units, time_units=time_units,
            max_gap_s=max_gap_s, check_units=check_units, val_files=val_files,
            test_files=test_files, val_subjects=val_subjects, test_subjects=test_subjects,
            val_trials=val_trials, test_trials=test_trials, include_bvh=include_bvh,
            real_share=finite_number("data.real_share", real_share, 0.0),
            train_phases=whole_number("data.train_phases", train_phases, 1),
            observed=observed_options(observed),  # a bad key fails here, not after the data are loaded
        )
        self.fps, self.layout = float(fps), layout
        self.t_in, self.t_out = frames_for(past_s, fps), frames_for(future_s, fps)
        self.batch_size, self.eval_batch_size = int(batch_size), int(eval_batch_size)
        self.train_stride, self.eval_stride, self.num_workers = int(train_stride), int(eval_stride), int(num_workers)
        self.splits: dict[str, list[MotionSequence]] | None = None
        self.datasets: dict[str, WindowDataset] = {}

    def prepare_splits(self) -> dict[str, list[MotionSequence]]:
        if self.splits is None:
            self.splits = load_sources(self.cfg)
        return self.splits

    def dataset(self, split: str) -> WindowDataset:
        if split not in self.datasets:
            seqs = self.prepare_splits()[split]
            if not seqs:
                raise ValueError(f"data: the {split} split of source {self.cfg['source']!r} is empty")
            stride = self.train_stride if split == "train" else self.eval_stride
            names = sorted({Path(s.source).name if s.source and s.source != "synthetic" else s.subject for s in seqs})
            shown = ", ".join(names[:5]) + (f" and {len(names) - 5} more" if len(names) > 5 else "")
            self.datasets[split] = WindowDataset(seqs, self.t_in, self.t_out, stride=stride,
                                                 name=f"{split} split of data.source={self.cfg['source']} ({shown})")
        return self.datasets[split]

    def setup(self, stage: str | None = None) -> None:
        self.prepare_splits()

    def axis_scale(self, canonicalize, max_windows: int = 4096, seed: int = 0, isotropic: bool = True) -> np.ndarray:
        """Standard deviation of training windows' past poses (the observed ones with ``observed``: what the model
        sees) in the forecaster's body frame: one value for all three axes (``isotropic``, so that the MSE
        weighs every direction as MPJPE does) or one per axis."""
        ds = self.dataset("train")
        rng = np.random.default_rng(seed)
        idx = rng.choice(len(ds), size=min(max_windows, len(ds)), replace=False)
        past = torch.stack([ds[int(i)][0] for i in idx])
        x, _, _ = canonicalize(past)
        x = x.reshape(-1, 3)
        std = x.std().expand(3) if isotropic else x.std(dim=0)
        return std.clamp_min(1e-3).numpy()

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        bs = self.batch_size if split == "train" else self.eval_batch_size
        return DataLoader(self.dataset(split), batch_size=bs, shuffle=shuffle, num_workers=self.num_workers,
                          drop_last=shuffle, persistent_workers=self.num_workers > 0)

    def _batches_trained(self) -> int | None:
        """Batches the attached trainer has trained on (``None`` without one): where the shuffled order resumes."""
        trainer = self.trainer
        if trainer is None:
            return None
        return int(trainer.global_step) * int(trainer.accumulate_grad_batches)

    def train_dataloader(self) -> DataLoader:
        """Shuffled full batches in an order fixed by the seed (``torch.initial_seed()``, set by ``seed``) and the
        epoch, resumed mid-epoch after a kill (:class:`~hriml.data.resumable.ResumableLoader`)."""
        return ResumableLoader(self.dataset("train"), self.batch_size, seed=torch.initial_seed() % 2**31,
                               progress=self._batches_trained, weights=self.train_weights(),
                               num_workers=self.num_workers, persistent_workers=self.num_workers > 0)

    def train_weights(self) -> torch.Tensor | None:
        """``data=mixed``: per-window sampling weights that draw a ``real_share`` of the training windows from
        the real sequences and the rest from the synthetic ones (``None``: uniform, every other source)."""
        if self.cfg["source"] != "mixed":
            return None
        share = self.cfg["real_share"]
        if share > 1:
            raise ValueError(f"data.real_share must be in [0, 1], got {share!r}")
        ds = self.dataset("train")
        real = torch.tensor([self.splits["train"][k].meta.get("origin") == "real" for k in ds.sequence_indices()])
        n_real, n_syn = int(real.sum()), int((~real).sum())
        if (share > 0 and n_real == 0) or (share < 1 and n_syn == 0):
            raise ValueError(f"data=mixed: {n_real} real and {n_syn} synthetic training windows cannot give "
                             f"real_share={share:g}")
        w = torch.where(real, share / max(n_real, 1), (1 - share) / max(n_syn, 1))
        return w.double()

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", False)

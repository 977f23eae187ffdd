"""The action classifier's data (seed 002, §5.2): the synthetic samples of :mod:`hriml.data.actions` split by
subject, and their Lightning data module (``hriml-train task=action``).

:class:`ActionDataModule` draws ``test_subjects`` of the ``n_subjects`` synthetic subjects with the seed; their
samples are the test split and never appear in training (there is no validation split). The training split
is the other subjects' samples that can be normalised (:func:`~hriml.data.action_features.features_2d`),
shuffled every epoch by a generator of its own seeded with ``seed``. That generator's state is the module's
``state_dict``, so it goes into every Lightning checkpoint: a run resumed from an epoch's end draws the batches
the uninterrupted run would have drawn.
"""

from __future__ import annotations

import time

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from hriml.data.action_features import features_2d
from hriml.data.actions import make_action_dataset

__all__ = ["ActionDataModule"]


class ActionDataModule(L.LightningDataModule):
    """``make_action_dataset(n_per_class, seed, n_subjects)`` split by subject (see the module doc).

    After :meth:`setup`: ``train`` (a ``TensorDataset`` of feature rows and labels), ``test_pixels`` /
    ``test_labels`` (every test sample's 2D pixels and label), ``test_subjects`` (their ids), ``n_train``,
    ``n_test`` (the test samples that can be normalised) and ``data_time_s`` (the time to generate the data).
    """

    def __init__(self, n_per_class: int = 8000, n_subjects: int = 16, test_subjects: int = 4, batch_size: int = 512,
                 seed: int = 0):
        super().__init__()
        if not 0 < test_subjects < n_subjects:
            raise ValueError(f"train_action: test_subjects must be in 1..{n_subjects - 1}, got {test_subjects}")
        self.n_per_class, self.n_subjects, self.n_test_subjects = int(n_per_class), int(n_subjects), int(test_subjects)
        self.batch_size, self.seed = int(batch_size), int(seed)
        self.generator = torch.Generator().manual_seed(self.seed)  # the training split's order, epoch by epoch
        self.train: TensorDataset | None = None

    def setup(self, stage: str | None = None) -> None:
        """Generate the samples and split them by subject (once; Lightning calls this again in ``fit``)."""
        if self.train is not None:
            return
        t0 = time.perf_counter()
        X, y, meta = make_action_dataset(self.n_per_class, seed=self.seed, n_subjects=self.n_subjects)
        self.data_time_s = time.perf_counter() - t0
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, 0x7E5]))
        test_ids = np.sort(rng.choice(self.n_subjects, self.n_test_subjects, replace=False))
        test = np.isin(meta["subject"], test_ids)
        feats, ok = features_2d(X)
        self.test_pixels, self.test_labels = X[test], y[test]
        self.test_subjects = [meta["subject_ids"][i] for i in test_ids]
        self.n_train, self.n_test = int((~test & ok).sum()), int((test & ok).sum())
        self.train = TensorDataset(torch.from_numpy(feats[~test & ok]), torch.from_numpy(y[~test & ok]))

    def train_dataloader(self) -> DataLoader:
        return DataLoader(self.train, batch_size=self.batch_size, shuffle=True, generator=self.generator)

    def state_dict(self) -> dict:
        """The shuffling generator's state (saved in each checkpoint)."""
        return {"generator": self.generator.get_state()}

    def load_state_dict(self, state_dict: dict) -> None:
        """Restore the shuffling generator of a checkpoint (a resumed run)."""
        self.generator.set_state(state_dict["generator"])

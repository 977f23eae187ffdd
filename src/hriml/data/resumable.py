"""A training loader that a killed run resumes exactly where it stopped.

Lightning resumes a run from its checkpoint (weights, optimiser, scheduler, step counters) but not the data
order: a plain ``DataLoader(shuffle=True)`` draws its permutation from the global RNG and restarts the epoch,
so a resumed run sees other batches than the uninterrupted one (Lightning warns "your dataloader is not
resumable"). Here each epoch's permutation is a pure function of ``(seed, epoch)``, and the position in it
is read off the trainer's step counter when the loader is iterated, so the batch after a resume is the
batch the uninterrupted run would have drawn. The loader is *stateful* for Lightning (``state_dict`` /
``load_state_dict``: the seed), which is what makes Lightning restore it.

Written here because torch's ``RandomSampler`` keeps no state and torchdata's ``StatefulDataLoader`` counts
the batches it has *yielded*, one ahead of the batches trained on when Lightning prefetches.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import torch
from torch.utils.data import DataLoader, Dataset, Sampler

__all__ = ["EpochSeededSampler", "ResumableLoader"]


class EpochSeededSampler(Sampler[int]):
    """Indices ``0..n-1`` in the order ``torch.randperm(n, generator=Generator(seed * 1_000_003 + epoch))``; with
    ``weights`` (``(n,)``, e.g. to mix two data sets at a ratio) ``n`` weighted draws with replacement instead.

    ``progress()`` returns the number of batches already trained on (``None`` without a trainer); on
    ``iter()`` the sampler starts at batch ``progress() % batches_per_epoch`` of epoch
    ``progress() // batches_per_epoch``. Without ``progress`` each ``iter()`` starts the next epoch.
    """

    def __init__(self, n: int, batch_size: int, seed: int, progress: Callable[[], int | None] | None = None,
                 weights: torch.Tensor | None = None):
        if n < batch_size:
            raise ValueError(f"EpochSeededSampler: {n} samples make no full batch of {batch_size}")
        if weights is not None and (weights.shape != (n,) or not bool(torch.isfinite(weights).all())
                                    or bool((weights < 0).any()) or float(weights.sum()) <= 0):
            raise ValueError(f"EpochSeededSampler: weights must be {n} finite values >= 0, not all 0")
        self.n, self.batch_size, self.seed, self.progress = int(n), int(batch_size), int(seed), progress
        self.weights = None if weights is None else weights.double()
        self._epochs_started = 0

    @property
    def batches_per_epoch(self) -> int:
        return self.n // self.batch_size  # the loader drops the last, partial batch

    def order(self, epoch: int) -> torch.Tensor:
        """Epoch ``epoch``'s indices: a permutation, or with ``weights`` ``n`` draws with replacement."""
        g = torch.Generator().manual_seed(self.seed * 1_000_003 + int(epoch))
        if self.weights is not None:
            return torch.multinomial(self.weights, self.n, replacement=True, generator=g)
        return torch.randperm(self.n, generator=g)

    def _position(self) -> tuple[int, int]:
        done = self.progress() if self.progress is not None else None
        if done is None:
            epoch, self._epochs_started = self._epochs_started, self._epochs_started + 1
            return epoch, 0
        return divmod(int(done), self.batches_per_epoch)

    def __iter__(self) -> Iterator[int]:
        epoch, batch = self._position()
        start = batch * self.batch_size
        return iter(self.order(epoch)[start: self.batches_per_epoch * self.batch_size].tolist())

    def __len__(self) -> int:
        return self.batches_per_epoch * self.batch_size


class ResumableLoader(DataLoader):
    """``DataLoader`` over an :class:`EpochSeededSampler` (full batches only), stateful for Lightning."""

    def __init__(self, dataset: Dataset, batch_size: int, seed: int, progress: Callable[[], int | None] | None = None,
                 weights: torch.Tensor | None = None, **kwargs):
        sampler = EpochSeededSampler(len(dataset), batch_size, seed, progress, weights)
        # a generator of its own: each iter() draws a worker base seed, which must not advance the global RNG
        # (dropout's), or a run resumed at an epoch boundary would draw other dropout masks
        generator = torch.Generator().manual_seed(int(seed))
        super().__init__(dataset, batch_size=batch_size, sampler=sampler, drop_last=True, generator=generator, **kwargs)

    def state_dict(self) -> dict:
        return {"seed": self.sampler.seed}

    def load_state_dict(self, state: dict) -> None:
        self.sampler.seed = int(state["seed"])

"""The seed's (002, §3.4) action recognizer: five linear layers with ReLU on one person's 2D joints (Eq. 8).

``l = f(P_i^2D, xi)`` (Eq. 8): the 2D pose ``P_i^2D`` of person ``i`` -> an action label of ``xi = ACTIONS``
(T-Pose, Sit, Stand, Operate). The seed's figure 5 shows five linear layers with ReLU; it gives no widths,
so ``hidden = (256, 256, 128, 64)`` is our choice.

Input: the 15 ``PANOPTIC15`` joints in pixels, normalised by ``hriml.data.actions.normalise_2d`` (relative to
the neck, divided by the 2D neck-pelvis length), flattened, **plus one visibility flag per joint**.

Missing joints (documented handling; a deviation from the seed, whose network sees only coordinates): a
NaN joint (confidence 0) enters as ``(0, 0)`` after normalisation with visibility flag 0, so the network
knows it is missing instead of reading a joint on the neck; the training data drop joints the same way
(out of the image, random dropout). A person whose neck or pelvis is missing cannot be normalised:
``predict`` returns ``-1`` ("unknown") for that person and ``predict_proba`` a row of NaN, never a guess.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from hriml.data.action_features import ACTIONS, UNKNOWN, check_pixels, features_2d, labels_of

__all__ = ["ActionClassifier", "features_2d", "UNKNOWN"]



class ActionClassifier(nn.Module):
    """Five ``nn.Linear`` layers with ReLU between them (Eq. 8); ``forward`` takes ``features_2d`` rows."""

    def __init__(self, n_joints: int = 15, hidden=(256, 256, 128, 64), n_classes: int = len(ACTIONS)):
        super().__init__()
        hidden = tuple(int(h) for h in hidden)
        if len(hidden) != 4:
            raise ValueError(f"ActionClassifier: hidden must give 4 widths (five linear layers), got {hidden}")
        self.n_joints, self.hidden, self.n_classes = int(n_joints), hidden, int(n_classes)
        self.n_features = 3 * self.n_joints  # x, y normalised + visibility flag per joint
        widths = (self.n_features, *hidden, self.n_classes)
        layers: list[nn.Module] = []
        for i in range(5):
            layers.append(nn.Linear(widths[i], widths[i + 1]))
            if i < 4:
                layers.append(nn.ReLU())
        self.net = nn.Sequential(*layers)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Features ``(N, 3 J)`` -> logits ``(N, n_classes)``."""
        if x.ndim != 2 or x.shape[1] != self.n_features:
            raise ValueError(f"ActionClassifier.forward: expected features (N, {self.n_features}), "
                             f"got {tuple(x.shape)}")
        return self.net(x)

    @torch.no_grad()
    def predict_proba(self, X_pixels) -> np.ndarray:
        """Pixels ``(N, J, 2)`` (or ``(J, 2)``) -> class probabilities ``(N, n_classes)``; NaN rows if unknown."""
        X = check_pixels(X_pixels, "X_pixels", self.n_joints)
        feats, ok = features_2d(X)
        was = self.training
        self.eval()
        p = torch.softmax(self(torch.from_numpy(feats).to(next(self.parameters()).device)), dim=-1).cpu().numpy()
        self.train(was)
        p[~ok] = np.nan
        return p

    def predict(self, X_pixels) -> np.ndarray:
        """Pixels ``(N, J, 2)`` (or ``(J, 2)``) -> labels ``(N,)`` int64 indexing ``ACTIONS``; ``-1`` if unknown."""
        return labels_of(self.predict_proba(X_pixels))

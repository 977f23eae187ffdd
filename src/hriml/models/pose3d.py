"""The bottom-up multi-person 3D pose CNN of the MHRI seed (``../shared/seeds/002_4aff0bbf65384545.txt`` §3.3).

An image goes through a MobileNetV3-style backbone; a 2D branch regresses ``N`` keypoint heatmaps and the
part affinity fields (two channels per limb of the layout's tree: ``2 (N - 1)`` maps, Eq. 6's second sum);
a 3D branch of ResNet blocks takes the features and the heatmaps and regresses ``3 N`` location maps (the
x, y, z of each joint, in metres in the camera frame, stored at and around the joint's pixels). Both
branches run ``stages`` times, each stage refining the previous one's maps (convolutional pose machines),
and every stage is supervised (intermediate supervision). :func:`pose3d_loss` is Eq. 6.

Hand-written: torchvision's MobileNetV3 would pull the CUDA build of PyTorch, and the heads are the seed's.
The backbone follows Howard et al. 2019 ("Searching for MobileNetV3"): inverted residual blocks with
depthwise convolutions, squeeze-and-excitation and hard-swish, at a width that trains on two CPU cores.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F

from hriml.skeleton import get_layout

__all__ = ["Pose3DNet", "pose3d_loss", "limbs_of", "MobileNetV3Small"]


def limbs_of(layout: str = "PANOPTIC15") -> list[tuple[int, int]]:
    """The PAF limbs: ``(parent, child)`` joint pairs of the layout's tree (``N - 1`` of them)."""
    lay = get_layout(layout)
    return [(p, c) for c, p in lay.bones]


def _make_divisible(v: float, d: int = 8) -> int:
    return max(d, int(v + d / 2) // d * d)


class _SE(nn.Module):
    """Squeeze-and-excitation with a hard-sigmoid gate (MobileNetV3)."""

    def __init__(self, ch: int):
        super().__init__()
        mid = _make_divisible(ch // 4)
        self.fc1, self.fc2 = nn.Conv2d(ch, mid, 1), nn.Conv2d(mid, ch, 1)

    def forward(self, x):
        s = F.adaptive_avg_pool2d(x, 1)
        return x * F.hardsigmoid(self.fc2(F.relu(self.fc1(s))))


class _InvertedResidual(nn.Module):
    """Expand 1x1 -> depthwise kxk (stride) -> [SE] -> project 1x1; a residual when shapes allow."""

    def __init__(self, cin: int, k: int, exp: int, cout: int, se: bool, hs: bool, stride: int):
        super().__init__()
        act = nn.Hardswish if hs else nn.ReLU
        layers: list[nn.Module] = []
        if exp != cin:
            layers += [nn.Conv2d(cin, exp, 1, bias=False), nn.BatchNorm2d(exp), act()]
        layers += [nn.Conv2d(exp, exp, k, stride, k // 2, groups=exp, bias=False), nn.BatchNorm2d(exp), act()]
        if se:
            layers.append(_SE(exp))
        layers += [nn.Conv2d(exp, cout, 1, bias=False), nn.BatchNorm2d(cout)]
        self.block = nn.Sequential(*layers)
        self.residual = stride == 1 and cin == cout

    def forward(self, x):
        y = self.block(x)
        return x + y if self.residual else y


# MobileNetV3-Small's first blocks (Howard et al. 2019, Table 2): kernel, expansion, out, SE, hard-swish, stride
_SMALL = [(3, 16, 16, True, False, 2), (3, 72, 24, False, False, 2), (3, 88, 24, False, False, 1),
          (5, 96, 40, True, True, 2), (5, 240, 40, True, True, 1), (5, 120, 48, True, True, 1)]


class MobileNetV3Small(nn.Module):
    """The first stages of MobileNetV3-Small, stride 16, scaled by ``width``; returns stride-8 features
    (the stride-16 ones upsampled and fused with stride 8, so the maps keep a useful resolution)."""

    def __init__(self, in_channels: int = 3, width: float = 1.0):
        super().__init__()
        c0 = _make_divisible(16 * width)
        self.stem = nn.Sequential(nn.Conv2d(in_channels, c0, 3, 2, 1, bias=False), nn.BatchNorm2d(c0), nn.Hardswish())
        blocks, cin = [], c0
        for k, e, c, se, hs, s in _SMALL:
            e, c = _make_divisible(e * width), _make_divisible(c * width)
            blocks.append(_InvertedResidual(cin, k, e, c, se, hs, s))
            cin = c
        self.blocks = nn.ModuleList(blocks)
        self.c8 = _make_divisible(24 * width)  # channels after block 2 (stride 8)
        self.c16 = cin
        self.out_channels = _make_divisible(64 * width)
        self.fuse = nn.Sequential(nn.Conv2d(self.c8 + self.c16, self.out_channels, 1, bias=False),
                                  nn.BatchNorm2d(self.out_channels), nn.Hardswish())

    def forward(self, x):
        x = self.stem(x)
        f8 = None
        for i, b in enumerate(self.blocks):
            x = b(x)
            if i == 2:
                f8 = x
        up = F.interpolate(x, size=f8.shape[-2:], mode="bilinear", align_corners=False)
        return self.fuse(torch.cat([f8, up], 1))


class _ResBlock(nn.Module):
    def __init__(self, ch: int):
        super().__init__()
        self.c1, self.b1 = nn.Conv2d(ch, ch, 3, 1, 1, bias=False), nn.BatchNorm2d(ch)
        self.c2, self.b2 = nn.Conv2d(ch, ch, 3, 1, 1, bias=False), nn.BatchNorm2d(ch)

    def forward(self, x):
        return F.relu(x + self.b2(self.c2(F.relu(self.b1(self.c1(x))))))


def _head(cin: int, mid: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, mid, 3, 1, 1), nn.ReLU(), nn.Conv2d(mid, mid, 3, 1, 1), nn.ReLU(),
                         nn.Conv2d(mid, cout, 1))


class Pose3DNet(nn.Module):
    """Image ``(B, C, H, W)`` -> per stage ``heatmaps (B, N, h, w)``, ``pafs (B, 2 (N-1), h, w)``,
    ``locmaps (B, 3 N, h, w)`` at ``h, w = H / 8, W / 8`` (k = 8, the seed's down-sampling factor).

    ``forward`` returns a list of ``stages`` dicts (the last is the prediction); ``predict`` the last only.
    ``in_channels``: 3 for RGB, 1 for a depth or thermal image, 2 for both.

    ``coords`` (CoordConv, Liu et al. 2018): the 3D branch also sees two channels of map-pixel coordinates
    (column and row relative to the map centre, divided by 32). The location maps hold *absolute*
    camera-frame x and y, which depend on where in the image a person stands; a fully convolutional
    branch cannot know that from appearance alone. Assumes the principal point near the image centre.

    ``input_skip``: the 3D branch also sees the input image itself, sampled at the map pixels (nearest
    neighbour). With a depth channel this hands the branch the metric depth of the surface at each pixel,
    which the location maps' z is close to; the backbone's normalised features keep it only coarsely. (Not
    in the seed, whose input is RGB; ``experiments/pose3d`` measures it.)
    """

    stride = 8

    @staticmethod
    def map_size(height: int, width: int) -> tuple[int, int]:
        """Output map size for an ``height x width`` image: three stride-2 convolutions, each ceil(n / 2)."""
        h, w = height, width
        for _ in range(3):
            h, w = (h + 1) // 2, (w + 1) // 2
        return h, w

    def __init__(self, layout: str = "PANOPTIC15", in_channels: int = 2, width: float = 1.0, stages: int = 2,
                 head_channels: int = 64, res_blocks: int = 2, coords: bool = True, input_skip: bool = False):
        super().__init__()
        self.coords, self.input_skip = bool(coords), bool(input_skip)
        lay = get_layout(layout)
        self.layout, self.n_joints = lay.name, lay.n_joints
        self.limbs = limbs_of(layout)
        N, L = lay.n_joints, len(self.limbs)
        self.backbone = MobileNetV3Small(in_channels, width)
        c = self.backbone.out_channels
        self.stages_2d = nn.ModuleList()
        self.stages_3d = nn.ModuleList()
        for s in range(stages):
            extra = 0 if s == 0 else N + 2 * L  # later stages see the previous stage's 2D maps
            self.stages_2d.append(_head(c + extra, head_channels, N + 2 * L))
            cin3 = c + N + (0 if s == 0 else 3 * N) + (2 if self.coords else 0) + (in_channels if input_skip else 0)
            self.stages_3d.append(nn.Sequential(nn.Conv2d(cin3, head_channels, 1), nn.ReLU(),
                                                *[_ResBlock(head_channels) for _ in range(res_blocks)],
                                                nn.Conv2d(head_channels, 3 * N, 1)))

    def forward(self, image: torch.Tensor) -> list[dict[str, torch.Tensor]]:
        C = self.backbone.stem[0].in_channels
        if not torch.jit.is_tracing():  # (ONNX export traces with symbolic sizes: no Python checks on them)
            self._check(image, C)
        f = self.backbone(image)
        N = self.n_joints
        grid = [self._coords(f)] if self.coords else []
        if self.input_skip:  # the input at the map pixels (nearest): metric depth straight to the 3D branch
            grid.append(F.interpolate(image, size=f.shape[-2:], mode="nearest"))
        out, prev2d, prevloc = [], None, None
        for head2d, head3d in zip(self.stages_2d, self.stages_3d):
            m2d = head2d(f if prev2d is None else torch.cat([f, prev2d], 1))
            heat, paf = m2d[:, :N], m2d[:, N:]
            x3 = torch.cat([f, heat] + grid + ([] if prevloc is None else [prevloc]), 1)
            loc = head3d(x3)
            out.append({"heatmaps": heat, "pafs": paf, "locmaps": loc})
            prev2d, prevloc = m2d, loc
        return out

    @staticmethod
    def _check(image: torch.Tensor, C: int) -> None:
        if image.ndim != 4 or image.shape[1] != C:
            raise ValueError(f"image: expected (B, {C}, H, W) ({C} channels, e.g. depth and thermal), got "
                             f"{tuple(image.shape)}")
        if image.shape[2] < 32 or image.shape[3] < 32:
            raise ValueError(f"image: expected at least 32 x 32 pixels (the network down-samples by 8), got "
                             f"{image.shape[2]} x {image.shape[3]}")

    @staticmethod
    def _coords(f: torch.Tensor) -> torch.Tensor:
        """``(B, 2, h, w)``: column and row of each map pixel relative to the map centre, / 32."""
        B, _, h, w = f.shape
        xs = (torch.arange(w, dtype=f.dtype, device=f.device) - (w - 1) / 2.0) / 32.0
        ys = (torch.arange(h, dtype=f.dtype, device=f.device) - (h - 1) / 2.0) / 32.0
        gx = xs.view(1, 1, 1, w).expand(B, 1, h, w)
        gy = ys.view(1, 1, h, 1).expand(B, 1, h, w)
        return torch.cat([gx, gy], 1)

    @torch.no_grad()
    def predict(self, image: torch.Tensor) -> dict[str, torch.Tensor]:
        return self.forward(image)[-1]


def pose3d_loss(outputs: list[dict[str, torch.Tensor]], target: dict[str, torch.Tensor], w_2d: float = 1.0,
                w_loc: float = 1.0, w_sup: float = 0.1, loc_mask: torch.Tensor | None = None) -> dict:
    """Eq. 6: ``L_total = w_2D L_2D + w_loc L_loc + w_sup L_sup`` over the stages' outputs.

    ``L_2D``: squared error of the heatmaps and PAFs against ``target["heatmaps"]``, ``target["pafs"]``;
    ``L_loc``: squared error of the location maps against ``target["locmaps"]`` where ``loc_mask`` (B, N, h, w)
    is set (the pixels around each visible joint; location maps are undefined elsewhere); both summed over
    every stage (intermediate supervision). ``L_sup``: as Eq. 6 prints it, ``sum_{i != j} ||M_i - M_j||^2``
    between the stages' location maps (within the mask), which pulls the stages' 3D estimates together.
    Sums over pixels are means here (the same minimiser, a scale the weights absorb). Returns the total and
    the parts.
    """
    N = target["heatmaps"].shape[1]
    mask = loc_mask if loc_mask is not None else torch.ones_like(target["locmaps"][:, :N])
    m3 = mask.repeat_interleave(3, dim=1) if mask.shape[1] == N else mask
    denom = m3.sum().clamp_min(1.0)
    l2d = sum(F.mse_loss(o["heatmaps"], target["heatmaps"]) + F.mse_loss(o["pafs"], target["pafs"]) for o in outputs)
    lloc = sum((((o["locmaps"] - target["locmaps"]) ** 2) * m3).sum() / denom for o in outputs)
    lsup = torch.zeros((), device=target["heatmaps"].device)
    for i in range(len(outputs)):
        for j in range(len(outputs)):
            if i != j:
                lsup = lsup + (((outputs[i]["locmaps"] - outputs[j]["locmaps"]) ** 2) * m3).sum() / denom
    total = w_2d * l2d + w_loc * lloc + w_sup * lsup
    return {"total": total, "l2d": l2d.detach(), "loc": lloc.detach(), "sup": lsup.detach()}

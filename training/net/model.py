"""HydraNet: a shared torchvision backbone with horizontal, vertical and optional depth heads.

    from training.net.model import HydraNet, ModelArgs
    model = HydraNet(ModelArgs(backbone="efficientnet_b0", depth=True))
    out = model(images)          # {"h": (B, 3) logits, "v": (B, 3) logits, "depth": (B, 1, H, W) in [0, 1]}
    two = HydraNet(ModelArgs(backbone="mobilenet_v3_small", depth=False, views=2))
    out = two(two_view_input(current, previous, last_move, has_previous))   # (B, 9, H, W) in

Two views (`views=2`): the current crop, the previous crop and the previous move stacked as
channels into the backbone's first convolution (early fusion: the network sees pixel shifts,
the parallax of a near occluder, at little extra cost).

docs/method.md §4: heads Linear(features -> 128) -> ReLU -> Linear(128 -> 3) on pooled
features; the depth decoder stacks ConvTranspose2d(k=4, s=2) + ReLU on the backbone's
last convolutional map (stride 32) back to the input resolution, ending in 1 channel
+ sigmoid.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
import torchvision
from torch import nn

from core.errors import UserError
from training.net.backbones import BACKBONES


class PretrainedUnavailable(UserError, RuntimeError):
    """ImageNet weights were asked for but cannot be had (offline, no cached copy)."""


DECODER_CHANNELS = (256, 128, 64, 32)  # then 1: five x2 upsamplings undo stride 32
VIEWS = (1, 2)
TWO_VIEW_CHANNELS = 9  # current RGB, previous RGB, previous move dh and dv, has-previous flag


def two_view_input(current: torch.Tensor, previous: torch.Tensor, last_move: torch.Tensor, has_previous: torch.Tensor) -> torch.Tensor:
    """(B, 9, H, W) network input of two views: normalised current and previous crops (B, 3, H, W), the move
    from the previous view to this one (B, 2) in {-1, 0, 1} and whether there is a previous view (B,).
    Without one (the first step, or a lost face before) the previous crop is the current one and the move 0."""
    b, _, height, width = current.shape
    has = has_previous.to(current.dtype).view(b, 1, 1, 1)
    previous = has * previous + (1 - has) * current
    planes = torch.cat([last_move.to(current.dtype).view(b, 2, 1, 1) * has, has], dim=1).expand(b, 3, height, width)
    return torch.cat([current, previous, planes], dim=1)


def _widen_first_conv(backbone: nn.Module, channels: int) -> None:
    """Replace the backbone's first convolution by one with `channels` input channels (freshly initialised)."""
    for parent in backbone.modules():
        for name, child in parent.named_children():
            if isinstance(child, nn.Conv2d):
                wide = nn.Conv2d(channels, child.out_channels, child.kernel_size, child.stride, child.padding, child.dilation,
                                 child.groups, child.bias is not None)
                setattr(parent, name, wide)
                return
    raise ValueError("the backbone has no convolution to widen")


@dataclass(frozen=True)
class ModelArgs:
    backbone: str = "efficientnet_b0"
    depth: bool = True
    pretrained: bool = False
    hidden: int = 128
    views: int = 1  # 2: the previous crop and move as well (two_view_input)

    def to_dict(self) -> dict:
        return asdict(self)


def _pretrained_weights(backbone: str):
    enum = getattr(torchvision.models, BACKBONES[backbone].weights)
    weights = enum.DEFAULT  # opt-in only (--pretrained): torchvision downloads these on first use
    try:
        weights.get_state_dict(progress=False, check_hash=True)
    except Exception as exc:  # URLError, OSError, HTTP errors: all mean "not available here"
        raise PretrainedUnavailable(
            f"--pretrained needs torchvision's ImageNet weights for {backbone} ({weights.url}); they are neither cached "
            f"in $TORCH_HOME nor downloadable here ({type(exc).__name__}). Train without --pretrained, or place the "
            "file in $TORCH_HOME/hub/checkpoints/"
        ) from exc
    return weights


def _head(features: int, hidden: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(features, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 3))


def _decoder(channels: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for out in DECODER_CHANNELS:
        layers += [nn.ConvTranspose2d(channels, out, kernel_size=4, stride=2, padding=1), nn.ReLU(inplace=True)]
        channels = out
    layers += [nn.ConvTranspose2d(channels, 1, kernel_size=4, stride=2, padding=1), nn.Sigmoid()]
    return nn.Sequential(*layers)


class HydraNet(nn.Module):
    def __init__(self, args: ModelArgs):
        super().__init__()
        self.args = args
        build = BACKBONES[args.backbone].build  # an unknown name raises UnknownName, listing the registered ones
        self.backbone, channels = build(_pretrained_weights(args.backbone) if args.pretrained else None)
        if args.views not in VIEWS:
            raise ValueError(f"views={args.views!r}; choose one of {VIEWS}")
        if args.views == 2:
            _widen_first_conv(self.backbone, TWO_VIEW_CHANNELS)
        self.pool = nn.AdaptiveAvgPool2d(1)
        self.horizontal = _head(channels, args.hidden)
        self.vertical = _head(channels, args.hidden)
        self.depth = _decoder(channels) if args.depth else None

    def forward(self, images: torch.Tensor) -> dict[str, torch.Tensor]:
        feature_map = self.backbone(images)
        pooled = torch.flatten(self.pool(feature_map), 1)
        out = {"h": self.horizontal(pooled), "v": self.vertical(pooled)}
        if self.depth is not None:
            depth = self.depth(feature_map)
            if depth.shape[-2:] != images.shape[-2:]:  # inputs not a multiple of 32
                depth = F.interpolate(depth, size=images.shape[-2:], mode="bilinear", align_corners=False)
            out["depth"] = depth
        return out


def hydra_loss(out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor], depth_weight: float = 0.8) -> dict[str, torch.Tensor]:
    """CE(h) + CE(v) with probability targets (hard labels are one-hot) + depth_weight * MSE(depth)."""
    losses = {"h": F.cross_entropy(out["h"].float(), batch["h"]), "v": F.cross_entropy(out["v"].float(), batch["v"])}
    if "depth" in out:
        losses["depth"] = F.mse_loss(out["depth"].float(), batch["depth"])
    losses["total"] = losses["h"] + losses["v"] + depth_weight * losses.get("depth", torch.zeros((), device=out["h"].device))
    return losses

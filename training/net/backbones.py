"""The torchvision backbones a HydraNet can stand on, registered by name (torchvision loads on first build).

    from training.net.backbones import BACKBONES, INPUT_SIZE
    body, channels = BACKBONES["resnet18"].build(weights=None)   # feature extractor to the last conv map
    BACKBONES["resnet18"].weights                                  # torchvision weights enum name

INPUT_SIZE is the thesis input (H, W): the crops as the sweep writes them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from core.registry import Registry

INPUT_SIZE = (160, 128)


@dataclass(frozen=True)
class Backbone:
    build: Callable  # weights -> (nn.Module to the last convolutional map (stride 32), its channels)
    weights: str  # torchvision weights enum, for --pretrained


def _efficientnet_b0(weights):
    import torchvision

    net = torchvision.models.efficientnet_b0(weights=weights)
    return net.features, 1280


def _mobilenet_v3(name: str):
    def build(weights):
        import torchvision

        net = getattr(torchvision.models, name)(weights=weights)
        return net.features, net.features[-1].out_channels
    return build


def _resnet(name: str):
    def build(weights):
        import torchvision
        from torch import nn

        net = getattr(torchvision.models, name)(weights=weights)
        body = nn.Sequential(net.conv1, net.bn1, net.relu, net.maxpool, net.layer1, net.layer2, net.layer3, net.layer4)
        return body, net.fc.in_features
    return build


BACKBONES: Registry[Backbone] = Registry("backbone", {
    "efficientnet_b0": Backbone(_efficientnet_b0, "EfficientNet_B0_Weights"),
    "mobilenet_v3_small": Backbone(_mobilenet_v3("mobilenet_v3_small"), "MobileNet_V3_Small_Weights"),
    "mobilenet_v3_large": Backbone(_mobilenet_v3("mobilenet_v3_large"), "MobileNet_V3_Large_Weights"),
    "resnet18": Backbone(_resnet("resnet18"), "ResNet18_Weights"),
    "resnet34": Backbone(_resnet("resnet34"), "ResNet34_Weights"),
    "resnet50": Backbone(_resnet("resnet50"), "ResNet50_Weights"),
})

import urllib.error

import pytest
import torch
import torchvision

from core.registry import UnknownName
from training.net.model import BACKBONES, HydraNet, ModelArgs, PretrainedUnavailable, hydra_loss


@pytest.mark.parametrize("backbone", sorted(BACKBONES))
@pytest.mark.parametrize("depth", [True, False])
def test_forward_backward_for_every_backbone(backbone, depth):
    torch.manual_seed(0)
    model = HydraNet(ModelArgs(backbone=backbone, depth=depth))
    images = torch.randn(2, 3, 64, 32)
    out = model(images)
    assert out["h"].shape == (2, 3) and out["v"].shape == (2, 3)
    batch = {"h": torch.tensor([[0.0, 0.0, 1.0], [0.3, 0.0, 0.7]]), "v": torch.tensor([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]),
             "depth": torch.rand(2, 1, 64, 32)}
    if depth:
        assert out["depth"].shape == batch["depth"].shape  # same resolution as the target crop
        assert 0.0 <= float(out["depth"].detach().min()) and float(out["depth"].detach().max()) <= 1.0
    else:
        assert "depth" not in out
    losses = hydra_loss(out, batch)
    losses["total"].backward()
    grads = [p.grad for p in model.parameters() if p.requires_grad]
    assert all(g is not None for g in grads) and torch.isfinite(losses["total"])
    if depth:
        total = {k: float(v.detach()) for k, v in losses.items()}
        assert total["total"] == pytest.approx(total["h"] + total["v"] + 0.8 * total["depth"], rel=1e-5)


def test_depth_head_restores_the_default_crop_size():
    model = HydraNet(ModelArgs(backbone="resnet18", depth=True)).eval()
    with torch.no_grad():
        assert model(torch.randn(1, 3, 160, 128))["depth"].shape == (1, 1, 160, 128)


def test_pretrained_offline_fails_at_once_with_a_clear_message(monkeypatch, tmp_path):
    monkeypatch.setenv("TORCH_HOME", str(tmp_path))  # no cached weights

    def offline(self, *args, **kwargs):
        raise urllib.error.URLError("network unreachable")

    monkeypatch.setattr(torchvision.models._api.WeightsEnum, "get_state_dict", offline)
    with pytest.raises(PretrainedUnavailable, match="--pretrained needs torchvision's ImageNet weights for resnet18"):
        HydraNet(ModelArgs(backbone="resnet18", pretrained=True))


def test_unknown_backbone_lists_the_choices():
    with pytest.raises(UnknownName, match="efficientnet_b0"):
        HydraNet(ModelArgs(backbone="vgg11"))

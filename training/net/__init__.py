"""The network: torchvision backbones, HydraNet, checkpoints."""

"""dlib's face-recognition ResNet, read from its own `.dat` file and run in PyTorch.

    from pipelines.face.dlib_resnet import load_dlib_resnet
    net = load_dlib_resnet(model_dir() / "dlib_face_recognition_resnet_model_v1.dat")
    vectors = net.embed(chips)        # (N, 150, 150, 3) uint8 aligned chips -> (N, 128) float32

Same weights and the same layers as `dlib.face_recognition_model_v1` (the test suite
checks the descriptors agree), but about 10x faster on one core: dlib-bin is built
without BLAS, PyTorch uses oneDNN. Each affine (frozen batch-norm) layer is folded into
the convolution before it.

The file is dlib's serialisation of `anet_type` (dlib/tools/python/src/face_recognition.cpp),
innermost layer first. Integers are "compact": one byte holding the byte count (and
0x80 for negative), then little-endian bytes. Strings are a compact length plus the
characters. Tensors are version 2, then num_samples, k, nr, nc, then raw float32 LE.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from core.errors import UserError

CHIP_SIZE = 150  # input_rgb_image_sized<150>
CHIP_PADDING = 0.25  # dlib's compute_face_descriptor default

# dlib's serialised layer names (as written by dlib 19.x/20.x) -> our record kinds
LAYER_KINDS = {"input_rgb_image_sized": "input", "con_4": "con", "affine_": "affine", "relu_": "relu", "max_pool_2": "max_pool",
               "avg_pool_2": "avg_pool", "add_prev_": "add_prev", "fc_2": "fc", "loss_metric_2": "loss_metric"}
# a name is stored as its compact length (b"\x01" + one byte) then the characters
_LAYER_PATTERN = re.compile(b"|".join(re.escape(bytes([1, len(n)]) + n.encode()) for n in LAYER_KINDS))


class ModelFileError(UserError, ValueError):
    """The .dat file is not the dlib face-recognition ResNet this reader knows."""


@dataclass
class Record:
    kind: str
    values: dict


class _Reader:
    def __init__(self, data: bytes, path: Path):
        self.data, self.path, self.pos = data, path, 0

    def fail(self, problem: str):
        raise ModelFileError(f"{self.path}: {problem} at byte {self.pos}; reinstall face-recognition-models (make setup)")

    def int(self) -> int:
        if self.pos >= len(self.data):
            self.fail("file ends inside a number")
        head = self.data[self.pos]
        size = head & 0x7F
        if size > 8:
            self.fail("bad integer")
        value = int.from_bytes(self.data[self.pos + 1:self.pos + 1 + size], "little")
        self.pos += 1 + size
        return -value if head & 0x80 else value

    def float(self) -> float:  # dlib's portable float: compact mantissa and exponent
        mantissa, exponent = self.int(), self.int()
        return float(np.ldexp(float(mantissa), exponent))

    def tensor(self) -> np.ndarray:
        if self.int() != 2:
            self.fail("unknown tensor version")
        shape = tuple(self.int() for _ in range(4))
        count = int(np.prod(shape))
        end = self.pos + 4 * count
        if count <= 0 or end > len(self.data):
            self.fail(f"tensor of shape {shape} does not fit in the file")
        array = np.frombuffer(self.data, dtype="<f4", count=count, offset=self.pos).reshape(shape)
        self.pos = end
        return array


def read_records(path: Path) -> list[Record]:
    """The layers of the .dat file in file order (innermost first), with the fields the network needs."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ModelFileError(f"{path}: cannot read the face model ({error.strerror}); reinstall face-recognition-models (make setup)") from None
    reader = _Reader(data, path)
    records = []
    for match in _LAYER_PATTERN.finditer(data):
        name = match.group()[2:].decode()
        reader.pos = match.end()
        if name == "input_rgb_image_sized":
            values = {"mean": [reader.float() for _ in range(3)]}
        elif name == "con_4":
            params = reader.tensor()
            filters, rows, cols, stride_y, stride_x, pad_y, pad_x = (reader.int() for _ in range(7))
            values = {"params": params.reshape(-1), "filters": filters, "kernel": (rows, cols), "stride": (stride_y, stride_x), "padding": (pad_y, pad_x)}
        elif name == "affine_":
            values = {"params": reader.tensor().reshape(-1)}
        elif name in ("max_pool_2", "avg_pool_2"):
            window_y, window_x, stride_y, stride_x, pad_y, pad_x = (reader.int() for _ in range(6))
            values = {"window": (window_y, window_x), "stride": (stride_y, stride_x), "padding": (pad_y, pad_x)}
        elif name == "fc_2":
            outputs, inputs = reader.int(), reader.int()
            values = {"outputs": outputs, "inputs": inputs, "params": reader.tensor().reshape(-1)}
        else:
            values = {}
        records.append(Record(LAYER_KINDS[name], values))
    return records


class DlibResNet(nn.Module):
    """Stem (conv 7x7/2, relu, max-pool 3/2), residual blocks, global average, linear 256 -> 128."""

    def __init__(self, mean: list[float], stem: nn.Conv2d, pool: tuple[int, int], blocks: list[tuple[nn.Conv2d, nn.Conv2d, bool]], fc: nn.Linear):
        super().__init__()
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32).view(1, 3, 1, 1))
        self.stem, self.pool_window, self.pool_stride, self.fc = stem, pool[0], pool[1], fc
        self.first = nn.ModuleList(b[0] for b in blocks)
        self.second = nn.ModuleList(b[1] for b in blocks)
        self.down = [b[2] for b in blocks]

    def forward(self, chips: torch.Tensor) -> torch.Tensor:
        """chips: (N, 3, 150, 150) float RGB in 0..255."""
        x = (chips - self.mean) / 256.0  # dlib's input_rgb_image normalisation
        x = F.max_pool2d(F.relu(self.stem(x)), self.pool_window, self.pool_stride)
        for first, second, down in zip(self.first, self.second, self.down):
            y = second(F.relu(first(x)))
            skip = F.avg_pool2d(x, 2, 2) if down else x
            x = F.relu(_add_padded(y, skip))
        return self.fc(x.mean(dim=(2, 3)))

    @torch.inference_mode()
    def embed(self, chips: np.ndarray) -> np.ndarray:
        """(N, 150, 150, 3) uint8 aligned face chips -> (N, 128) float32 descriptors."""
        batch = torch.from_numpy(np.ascontiguousarray(chips)).to(self.mean.device).permute(0, 3, 1, 2).float()
        return self.forward(batch).cpu().numpy().astype(np.float32)

    @classmethod
    def from_records(cls, records: list[Record], path: Path) -> "DlibResNet":
        kinds = [r.kind for r in records]

        def fail(problem: str):
            raise ModelFileError(f"{path}: {problem}; this is not dlib's face-recognition ResNet (dlib_face_recognition_resnet_model_v1.dat)")

        if kinds[:1] != ["loss_metric"] or kinds[1:6] != ["input", "con", "affine", "relu", "max_pool"] or kinds[-2:] != ["avg_pool", "fc"]:
            fail(f"unexpected layer order {kinds[:6]} ... {kinds[-2:]}")
        mean = records[1].values["mean"]
        channels = 3
        stem, channels = _folded_conv(records[2], records[3], channels, fail)
        pool = records[5].values
        if pool["padding"] != (0, 0):
            fail("padded stem pooling")
        blocks, i = [], 6
        while i < len(records) - 2:
            window = kinds[i:i + 5]
            if window != ["con", "affine", "relu", "con", "affine"]:
                fail(f"unexpected residual block {window} at layer {i}")
            first, width = _folded_conv(records[i], records[i + 1], channels, fail)
            second, width = _folded_conv(records[i + 3], records[i + 4], width, fail)
            tail = kinds[i + 5:i + 8]
            down = tail[:1] == ["avg_pool"]
            if down and (tail != ["avg_pool", "add_prev", "relu"] or records[i + 5].values["window"] != (2, 2)):
                fail(f"unexpected down-sampling block {tail} at layer {i}")
            if not down and tail[:2] != ["add_prev", "relu"]:
                fail(f"unexpected residual block end {tail[:2]} at layer {i}")
            blocks.append((first, second, down))
            channels, i = width, i + (8 if down else 7)
        fc_record = records[-1].values
        if fc_record["inputs"] != channels or fc_record["params"].size != channels * fc_record["outputs"]:
            fail("final layer does not match the last block")
        fc = nn.Linear(channels, fc_record["outputs"], bias=False)
        fc.weight.data = torch.from_numpy(fc_record["params"].reshape(channels, fc_record["outputs"]).T.copy())  # dlib stores (in, out)
        return cls(mean, stem, (pool["window"][0], pool["stride"][0]), blocks, fc)


def _folded_conv(con: Record, affine: Record, in_channels: int, fail) -> tuple[nn.Conv2d, int]:
    """A convolution with the following affine layer (y = gamma * x + beta) folded in."""
    v = con.values
    out, (kh, kw) = v["filters"], v["kernel"]
    weights = out * in_channels * kh * kw
    if v["params"].size != weights + out:
        fail(f"convolution with {v['params'].size} parameters, expected {weights + out}")
    scale = affine.values["params"]
    if scale.size != 2 * out:
        fail(f"affine layer with {scale.size} parameters after a {out}-filter convolution")
    gamma, beta = scale[:out], scale[out:]
    conv = nn.Conv2d(in_channels, out, (kh, kw), stride=v["stride"], padding=v["padding"])
    w = v["params"][:weights].reshape(out, in_channels, kh, kw) * gamma[:, None, None, None]
    conv.weight.data = torch.from_numpy(np.ascontiguousarray(w, dtype=np.float32))
    conv.bias.data = torch.from_numpy((v["params"][weights:] * gamma + beta).astype(np.float32))
    return conv, out


def _add_padded(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """dlib's add_prev: the larger of each dimension, missing entries (bottom, right, extra channels) taken as 0."""
    shape = [max(x, y) for x, y in zip(a.shape[1:], b.shape[1:])]

    def grow(t):
        pad = (0, shape[2] - t.shape[3], 0, shape[1] - t.shape[2], 0, shape[0] - t.shape[1])
        return F.pad(t, pad) if any(pad) else t

    return grow(a) + grow(b)


@lru_cache(maxsize=2)
def load_dlib_resnet(path: Path) -> DlibResNet:
    """The PyTorch network built from dlib's .dat file (eval mode, no gradients), once per process."""
    net = DlibResNet.from_records(read_records(Path(path)), Path(path))
    return net.eval().requires_grad_(False)

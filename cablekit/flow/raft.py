"""RAFT optical flow through torchvision (the ``raft`` extra), from a local weights file.

RAFT (Teed and Deng, ECCV 2020) is accurate but slow on a CPU: RAFT-small
takes about 0.8-1.6 s per 640x480 pair on one, so it is meant for offline
runs over recorded sequences or for a machine with a GPU (``device="cuda"``);
the default DIS estimator is the one to run online beside a robot.

Nothing is downloaded at run time: the user points to a state-dict file
(``torch.save(model.state_dict(), path)``) of torchvision's ``raft_small`` or
``raft_large``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError, MissingDependencyError
from cablekit.flow.base import check_image_pair, full_valid_mask

#: torchvision model builders RAFT can use.
RAFT_MODELS = ("raft_small", "raft_large")

#: RAFT works on images whose sides are multiples of this.
RAFT_STRIDE = 8


@dataclass(frozen=True)
class RAFTConfig:
    """Settings of the RAFT estimator.

    Parameters
    ----------
    weights : str or Path
        State-dict file of the chosen torchvision model.
    model : {"raft_small", "raft_large"}
    device : str
        torch device, ``"cpu"`` or ``"cuda"`` (``"cuda:1"``...).
    flow_updates : int
        Recurrent refinement iterations (torchvision's default is 12).
    """

    weights: str | Path
    model: str = "raft_small"
    device: str = "cpu"
    flow_updates: int = 12

    def __post_init__(self) -> None:
        if self.model not in RAFT_MODELS:
            raise InputError(f"model: expected one of {', '.join(RAFT_MODELS)}, got {self.model!r}")
        if self.flow_updates < 1:
            raise InputError(f"flow_updates: expected >= 1, got {self.flow_updates}")


def import_torch():
    """``(torch, torchvision.models.optical_flow)`` or a :class:`MissingDependencyError`."""
    try:
        import torch
        from torchvision.models import optical_flow
    except ImportError as exc:
        raise MissingDependencyError(
            f"flow raft: needs torch and torchvision ({exc.name or exc} is missing); "
            "install them with: pip install 'cablekit[raft]'"
        ) from None
    return torch, optical_flow


def clean_state_dict(state: object, path: Path) -> dict:
    """The model's state dict from a loaded file: unwraps ``{"model": ...}`` and ``module.``."""
    if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
        state = state["state_dict"]
    elif isinstance(state, dict) and "model" in state and isinstance(state["model"], dict):
        state = state["model"]
    if not isinstance(state, dict):
        raise FormatError(f"{path}: expected a RAFT state dict, got {type(state).__name__}")
    return {k.removeprefix("module."): v for k, v in state.items()}


def load_raft(config: RAFTConfig):
    """Build the torchvision RAFT model and load the weights file; model in eval mode.

    Raises
    ------
    InputError
        When the weights file does not exist.
    MissingDependencyError
        When torch or torchvision is not installed.
    FormatError
        When the file is not a state dict of the chosen model.
    """
    path = Path(config.weights)
    if not path.is_file():
        raise InputError(f"weights: RAFT weights file {path} does not exist")
    torch, optical_flow = import_torch()
    model = getattr(optical_flow, config.model)(weights=None, progress=False)
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
        model.load_state_dict(clean_state_dict(state, path))
    except (RuntimeError, OSError, ValueError, KeyError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise FormatError(f"{path}: not {config.model} weights ({first})") from None
    return model.to(config.device).eval()


def padding_to_stride(height: int, width: int, stride: int = RAFT_STRIDE) -> tuple[int, int]:
    """Rows and columns to add (bottom, right) so both sides are multiples of ``stride``."""
    return (-height) % stride, (-width) % stride


def to_raft_tensor(torch, rgb: np.ndarray, device: str):
    """``(H, W, 3)`` uint8 RGB to RAFT's ``(1, 3, H', W')`` float input in [-1, 1], padded."""
    h, w = rgb.shape[:2]
    pad_rows, pad_cols = padding_to_stride(h, w)
    padded = np.pad(rgb, ((0, pad_rows), (0, pad_cols), (0, 0)), mode="edge")
    tensor = torch.from_numpy(np.ascontiguousarray(padded)).permute(2, 0, 1)[None]
    return (tensor.to(device).float() / 127.5 - 1.0).contiguous()


class RAFTFlow:
    """torchvision RAFT optical flow from a local weights file.

    About 1 s per 640x480 pair on a CPU: for offline runs or a GPU. The model
    is loaded once, on construction.

    Parameters
    ----------
    config : RAFTConfig
    """

    name = "raft"

    def __init__(self, config: RAFTConfig) -> None:
        self.config = config
        self._model = load_raft(config)
        self._torch, _ = import_torch()

    def __call__(
        self, target: np.ndarray, image: np.ndarray, *, index: int | None = None
    ) -> np.ndarray:
        """Flow from ``target`` to ``image``, ``(H, W, 2)`` float32 pixels, target frame."""
        target, image = check_image_pair(target, image)
        torch = self._torch
        h, w = target.shape[:2]
        with torch.inference_mode():
            # RAFT(image1, image2) returns the flow at image1's pixels into image2.
            predictions = self._model(
                to_raft_tensor(torch, target, self.config.device),
                to_raft_tensor(torch, image, self.config.device),
                num_flow_updates=self.config.flow_updates,
            )
        flow = predictions[-1][0].permute(1, 2, 0).cpu().numpy()
        return np.ascontiguousarray(flow[:h, :w], dtype=np.float32)

    def valid_mask(self, height: int, width: int) -> np.ndarray:
        return full_valid_mask(height, width)

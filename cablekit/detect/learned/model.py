"""The shipped cable-mask network, run with onnxruntime on the CPU.

The ONNX file ships inside the package (``models/cable_mask.onnx``) with its
sha256 (``cable_mask.onnx.sha256``, checked at load) and its training record
(``cable_mask.json``: config, data seeds, metrics). Nothing is downloaded.

Example
-------
>>> import numpy as np
>>> from cablekit.detect.learned import cable_probability
>>> prob = cable_probability(np.zeros((120, 160, 3), np.uint8))
>>> prob.shape, prob.dtype
((120, 160), dtype('float32'))
"""

from __future__ import annotations

import functools
import hashlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError, MissingDependencyError

#: The shipped models, inside this package: the mask model (``cablekit mask``, ``reconstruct``,
#: :func:`cable_probability`) and MCor's prior (:func:`cablekit.detect.prior.model_prior`). The
#: prior stays the model the fused defaults were chosen with (cable_prior.onnx) until they are chosen
#: again with a newer one (``benchmarks/choose_defaults.py``).
MODEL_DIR = Path(__file__).parent / "models"
MODEL_FILE = MODEL_DIR / "cable_mask.onnx"
PRIOR_MODEL_FILE = MODEL_DIR / "cable_prior.onnx"
#: Input sizes are padded to multiples of this (the network's total stride).
STRIDE = 32
#: ``InferenceConfig.mirrors`` names and the image axis each one flips.
MIRROR_AXES = {"horizontal": 1, "vertical": 0}


@dataclass(frozen=True)
class InferenceConfig:
    """How images are run.

    Parameters
    ----------
    threads : int
        onnxruntime intra-op threads (1 = one core).
    max_side : int
        Images whose longer side exceeds this are shrunk for the network and
        the probability map is enlarged back to the input's size.
    working_width : int or None
        Scale-aware inference: images wider than this are shrunk to this
        width (aspect kept) before the network, so cable widths in pixels
        match the training images, and the probability is enlarged back to
        the input's size (bilinear, so the 0.5 level stays sharp). ``None``
        runs every image at its own size (up to ``max_side``). The default,
        448 px (the shipped model's training width), was chosen on the
        validation seeds 999 (640x360) and 998 (1280x720).
    max_enlarge : float
        Images narrower than ``working_width`` are enlarged towards it by at most
        this factor (bicubic), so thin cables get more pixels; the probability
        is shrunk back (area). 1 (the default) never enlarges.
    mirrors : tuple of str
        Test-time mirrors: the probability is the mean of the network's output
        on the image and on each of these mirror images (``"horizontal"``,
        ``"vertical"``), mirrored back. Each costs one more pass. The default, one
        horizontal mirror (two passes, within 30 ms per 640x480 image on one core), was
        chosen on the 30 real validation photos, where it raised the mean IoU by 0.017;
        ``()`` runs one pass.
    """

    threads: int = 1
    max_side: int = 2048
    working_width: int | None = 448
    max_enlarge: float = 1.0
    mirrors: tuple[str, ...] = ("horizontal",)

    def __post_init__(self) -> None:
        from cablekit.limits import check_threads

        check_threads(self.threads)


def expected_sha256(model_path: Path) -> str:
    """The hash recorded in ``<model>.sha256`` (first word)."""
    path = Path(model_path).with_name(Path(model_path).name + ".sha256")
    try:
        return path.read_text().split()[0].strip().lower()
    except (OSError, IndexError):
        raise FormatError(f"{path}: missing or empty (the model's sha256)") from None


class CableMaskModel:
    """A loaded cable-mask ONNX model.

    Parameters
    ----------
    path : Path, optional
        ONNX file (default: the shipped one); its ``.sha256`` file must match.
    config : InferenceConfig

    Raises
    ------
    FormatError
        When the file is missing, its sha256 does not match, or onnxruntime cannot load it.
    """

    def __init__(self, path: Path | None = None, config: InferenceConfig | None = None) -> None:
        try:
            import onnxruntime as ort
        except ImportError:
            raise MissingDependencyError(
                "the learned mask needs onnxruntime: pip install onnxruntime"
            ) from None
        self.path = Path(path) if path is not None else MODEL_FILE
        self.config = config or InferenceConfig()
        working = self.config.working_width
        if (
            self.config.threads < 1
            or self.config.max_side < STRIDE
            or (working is not None and working < STRIDE)
            or not self.config.max_enlarge >= 1.0
        ):
            raise InputError(
                f"inference config: threads >= 1, max_side >= {STRIDE} and max_enlarge >= 1 "
                f"expected, got {self.config}"
            )
        unknown = [m for m in self.config.mirrors if m not in MIRROR_AXES]
        if unknown:
            raise InputError(
                f"inference config: mirrors must be among {sorted(MIRROR_AXES)}, got {unknown}"
            )
        try:
            blob = self.path.read_bytes()
        except OSError as exc:
            raise FormatError(f"{self.path}: cannot read the model ({exc.strerror})") from None
        digest = hashlib.sha256(blob).hexdigest()
        if digest != expected_sha256(self.path):
            raise FormatError(
                f"{self.path}: sha256 {digest[:12]}... does not match its .sha256 file"
            )
        options = ort.SessionOptions()
        options.intra_op_num_threads = self.config.threads
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        try:
            self._session = ort.InferenceSession(blob, options, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise FormatError(f"{self.path}: onnxruntime cannot load it ({exc})") from None
        self._input = self._session.get_inputs()[0].name

    def probability(self, rgb: np.ndarray) -> np.ndarray:
        """Cable probability of every pixel, ``(H, W)`` float32 in [0, 1] (see :func:`cable_probability`)."""
        image = as_rgb_float(rgb)
        h, w = image.shape[:2]
        scale = working_scale(w, h, self.config)
        shrink = scale < 1.0
        if scale != 1.0:
            size = (max(round(w * scale), 1), max(round(h * scale), 1))
            image = cv2.resize(
                image, size, interpolation=cv2.INTER_AREA if shrink else cv2.INTER_CUBIC
            )
            image = np.clip(image, 0.0, 1.0)
        prob = self._mirror_mean(image)
        if scale != 1.0:
            prob = cv2.resize(
                prob, (w, h), interpolation=cv2.INTER_LINEAR if shrink else cv2.INTER_AREA
            )
        return np.clip(prob, 0.0, 1.0).astype(np.float32)

    def _mirror_mean(self, image: np.ndarray) -> np.ndarray:
        """The network's ``(h, w)`` output on ``image``, averaged over ``config.mirrors``."""
        prob = self._run(image)
        for name in self.config.mirrors:
            axis = MIRROR_AXES[name]
            prob += np.flip(self._run(np.ascontiguousarray(np.flip(image, axis))), axis)
        return prob / (1 + len(self.config.mirrors))

    def _run(self, image: np.ndarray) -> np.ndarray:
        """Pad ``(h, w, 3)`` float32 to the stride, run the network, crop back: ``(h, w)``."""
        h, w = image.shape[:2]
        ph, pw = (-h) % STRIDE, (-w) % STRIDE
        mode = "reflect" if ph < h and pw < w else "edge"
        padded = np.pad(image, ((0, ph), (0, pw), (0, 0)), mode=mode) if ph or pw else image
        x = np.ascontiguousarray(padded.transpose(2, 0, 1)[None])
        out = self._session.run(None, {self._input: x})[0]
        return out[0, 0, :h, :w]


def working_scale(width: int, height: int, config: InferenceConfig) -> float:
    """The factor an image of ``width x height`` px is resized by before the network (at most
    ``config.max_enlarge``; never past ``config.max_side``)."""
    limit = config.max_side / max(width, height)
    if config.working_width is None:
        return min(1.0, limit)
    return min(config.working_width / width, config.max_enlarge, limit)


def as_rgb_float(rgb: np.ndarray) -> np.ndarray:
    """Check an image and return it as ``(H, W, 3)`` float32 RGB in [0, 1].

    Accepts ``(H, W, 3)`` or grey ``(H, W)`` arrays, uint8 (0-255) or float (0-1).

    Raises
    ------
    InputError
        On another shape, an empty image, a non-finite or out-of-range float value.
    """
    a = np.asarray(rgb)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] != 3 or a.shape[0] < 1 or a.shape[1] < 1:
        raise InputError(f"image: expected (H, W, 3) RGB or (H, W) grey, got shape {np.shape(rgb)}")
    if a.dtype == np.uint8:
        return a.astype(np.float32) / 255.0
    if not np.issubdtype(a.dtype, np.floating):
        raise InputError(f"image: expected uint8 or float in [0, 1], got {a.dtype}")
    if not np.all(np.isfinite(a)) or a.min() < 0.0 or a.max() > 1.0:
        raise InputError("image: float values must be finite and in [0, 1]")
    return a.astype(np.float32)


@functools.lru_cache(maxsize=4)
def shipped_model(
    config: InferenceConfig | None = None, path: Path = MODEL_FILE
) -> CableMaskModel:
    """A shipped model (default: the mask model, :data:`MODEL_FILE`) with an
    :class:`InferenceConfig` (default: one thread, working width 448), loaded once per
    config and file."""
    return CableMaskModel(path=path, config=config or InferenceConfig())


def cable_probability(rgb: np.ndarray, model: CableMaskModel | None = None) -> np.ndarray:
    """Probability that each pixel shows a cable, from one image.

    Parameters
    ----------
    rgb : (H, W, 3) uint8 array (RGB) or float in [0, 1]; (H, W) grey is accepted.
        Any size: padded to multiples of 32 internally (and shrunk when its
        longer side exceeds ``InferenceConfig.max_side``).
    model : CableMaskModel, optional
        Default: the shipped model on one thread.

    Returns
    -------
    (H, W) float32 array in [0, 1], at the input's size.
    """
    return (model or shipped_model()).probability(rgb)


def cable_mask(
    rgb: np.ndarray, threshold: float = 0.5, model: CableMaskModel | None = None
) -> np.ndarray:
    """``(H, W)`` bool cable mask: :func:`cable_probability` > ``threshold``."""
    if not 0.0 < threshold < 1.0:
        raise InputError(f"threshold: expected a value in (0, 1), got {threshold}")
    return cable_probability(rgb, model) > threshold

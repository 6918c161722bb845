"""Cable prior of the target image: where cables can be (not in paper 000).

MCor with a CPU flow (DIS) segments a band of background beside the moved
cable, where the flow bleeds the cable's motion. A per-pixel cable
probability ``P(p)`` of the target image, float32 (H, W) in [0, 1], gates
every method: ``mcor_prior`` and ``mseg_prior`` (see
:mod:`cablekit.interactive.result`) segment only where ``P > prior_min``.

Prior sources (:func:`cable_prior`), computed once per target image:

* ``"model"``: the shipped learned model
  (``cablekit.detect.learned.cable_probability``), imported lazily;
* ``"truth"``: the simulator's ground truth, the union of the visible cable
  masks ``<sequence>/ground_truth/instance_mask_CC.png`` (every cable, not
  only the grasped one): the ceiling of a perfect prior;
* a file: a probability image (8-bit PNG / 16-bit PNG scaled to [0, 1], or a
  ``.npy`` float array), of the target image's size;
* a folder (evaluation): ``<folder>/<sequence>.png`` or ``.npy`` per sequence;
* ``"none"``: no prior.

A prior that does not see the moved cable (an image unlike any the model was
trained on) removes what MCor found; :func:`prior_keeps_mcor` tells, so that
``cablekit segment``'s default can fall back to MCor alone. Where it misses only
some regions of what MCor found, the fused method keeps those regions as MCor
segments them (:mod:`cablekit.interactive.fallback`).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.interactive.config import PRIOR_KEPT_MIN, PRIOR_KEPT_MIN_PIXELS, SegmentationConfig
from cablekit.interactive.result import SegmentationResult, union

#: Named prior sources (anything else is a file or folder path).
PRIOR_NAMES = ("none", "model", "truth")
#: Folder of the simulator's ground truth inside a sequence, and its instance masks.
TRUTH_DIR = "ground_truth"
TRUTH_GLOB = "instance_mask_*.png"
#: File endings a prior file may have.
PRIOR_SUFFIXES = (".png", ".npy")


def check_prior(prior: np.ndarray, shape: tuple[int, int], name: str) -> np.ndarray:
    """A prior as (H, W) float32 in [0, 1]; raises :class:`InputError` naming ``name``.

    Parameters
    ----------
    prior : (H, W) array
    shape : (H, W) expected size (the target image's)
    name : str
        The file or option, for the message.
    """
    p = np.asarray(prior)
    if p.ndim != 2 or p.shape != tuple(shape):
        raise InputError(f"{name}: expected a prior of size {shape[1]}x{shape[0]}, got {p.shape}")
    if not np.issubdtype(p.dtype, np.number) and p.dtype != bool:
        raise InputError(f"{name}: expected numbers, got dtype {p.dtype}")
    p = p.astype(np.float32)
    if not np.isfinite(p).all():
        raise InputError(f"{name}: the prior has NaN or infinite values")
    if p.size and (p.min() < 0 or p.max() > 1):
        raise InputError(f"{name}: expected probabilities in [0, 1], got [{p.min()}, {p.max()}]")
    return p


def read_prior_file(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """Read a prior file: ``.npy`` (float in [0, 1] or bool) or PNG (8 / 16 bit, scaled).

    Raises
    ------
    InputError
        Missing file, unknown ending, wrong size or values outside [0, 1].
    FormatError
        Unreadable or corrupt file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--prior {path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            data = np.load(path, allow_pickle=False)
        except (OSError, ValueError, EOFError) as exc:
            raise FormatError(f"{path}: not a readable .npy array ({exc})") from None
    elif suffix == ".png":
        from cablekit.io.images import read_image

        image = read_image(path, cv2.IMREAD_UNCHANGED)
        if image.ndim == 3:
            image = image[..., :3].max(axis=2)
        scale = 65535.0 if image.dtype == np.uint16 else 255.0
        data = image.astype(np.float32) / np.float32(scale)
    else:
        raise InputError(f"--prior {path}: expected a .png or .npy file")
    return check_prior(data, shape, str(path))


def truth_prior(sequence_dir: Path, shape: tuple[int, int]) -> np.ndarray:
    """The simulator's all-cable mask of the target image as a 0 / 1 prior.

    Raises
    ------
    InputError
        The sequence has no ``ground_truth/instance_mask_*.png`` (not simulated).
    """
    folder = Path(sequence_dir) / TRUTH_DIR
    files = sorted(folder.glob(TRUTH_GLOB))
    if not files:
        raise InputError(
            f"--prior truth: {folder} has no {TRUTH_GLOB} (only simulated sequences have it)"
        )
    prior = np.zeros(shape, np.float32)
    from cablekit.io.images import read_image

    for f in files:
        image = read_image(f, cv2.IMREAD_GRAYSCALE)
        if image.shape != tuple(shape):
            raise InputError(f"{f}: expected size {shape[1]}x{shape[0]}, got {image.shape[::-1]}")
        prior[image > 0] = 1.0
    return prior


#: The learned model's working width for the prior (``InferenceConfig``). The prior's boundary
#: decides MCor's precision (DIS bleeds beside the cable), so it runs at a working width of
#: 960 px, enlarging a 640x360 target 1.5x (thin cables get more pixels) and shrinking a
#: 1280x720 one to 0.75x, and it averages the image and its two mirror images (three
#: passes, once per target image). Chosen on validation F_0.4 of MCor + prior over the
#: validation splits of seeds 6161, 8282 and 6606 (8 sequences each): one pass at 640
#: gave 0.666 / 0.614 / 0.657, three at 640 0.678 / 0.619 / 0.687, three at 960
#: 0.706 / 0.634 / 0.707, three at 1120 0.718 / 0.635 / 0.698 (the cheaper 960 is kept).
#: At 1280x720 (seed 8888) shrinking to 960 and running at the image's own size are level
#: at the fixed defaults (validation F_0.4 0.696 / 0.694).
PRIOR_WORKING_WIDTH = 960
#: The prior's largest enlargement (``InferenceConfig.max_enlarge``): 1.5x, as validated on
#: 640x360 targets; smaller images are not enlarged further.
PRIOR_MAX_ENLARGE = 1.5
#: The prior's test-time mirrors (``InferenceConfig.mirrors``).
PRIOR_MIRRORS = ("horizontal", "vertical")


def model_prior(rgb: np.ndarray) -> np.ndarray:
    """The shipped prior model's (``cable_prior.onnx``) cable probability of an RGB image,
    (H, W) float32, at :data:`PRIOR_WORKING_WIDTH` (enlarged at most :data:`PRIOR_MAX_ENLARGE`, or shrunk),
    averaged over :data:`PRIOR_MIRRORS`.

    Raises
    ------
    InputError
        The learned model is not installed in this version of cablekit.
    """
    try:
        from cablekit.detect.learned import InferenceConfig, cable_probability, shipped_model
        from cablekit.detect.learned.model import PRIOR_MODEL_FILE
    except ImportError:
        raise InputError(
            "--prior model: this cablekit has no learned cable model (cablekit.detect.learned); "
            "use --prior truth, a probability file, or none"
        ) from None
    image = np.asarray(rgb)
    model = shipped_model(InferenceConfig(**_prior_inference()), PRIOR_MODEL_FILE)
    return check_prior(cable_probability(image, model), image.shape[:2], "--prior model")


def _prior_inference() -> dict:
    """The ``InferenceConfig`` fields :func:`model_prior` sets."""
    return {
        "working_width": PRIOR_WORKING_WIDTH,
        "max_enlarge": PRIOR_MAX_ENLARGE,
        "mirrors": PRIOR_MIRRORS,
    }


def model_prior_settings() -> dict:
    """How :func:`model_prior` runs, for a result's record: the prior model's sha256, the
    working width, the largest enlargement and the mirrors."""
    from cablekit.detect.learned.model import PRIOR_MODEL_FILE, expected_sha256

    return {"model_sha256": expected_sha256(PRIOR_MODEL_FILE), **_prior_inference()}


def prior_file_in(folder: Path, sequence: str) -> Path:
    """``<folder>/<sequence>.png`` or ``.npy`` (the first that exists)."""
    for suffix in PRIOR_SUFFIXES:
        path = Path(folder) / f"{sequence}{suffix}"
        if path.is_file():
            return path
    raise InputError(f"--prior {folder}: no {sequence}.png or {sequence}.npy")


def check_prior_source(source: str) -> str:
    """Validate a ``--prior`` value: a name of :data:`PRIOR_NAMES` or an existing path."""
    if not isinstance(source, str) or not source:
        raise InputError(f"--prior: expected {'|'.join(PRIOR_NAMES)} or a path, got {source!r}")
    if source in PRIOR_NAMES:
        return source
    if not Path(source).exists():
        raise InputError(f"--prior {source}: no such file or folder")
    return source


def cable_prior(
    source: str, target_rgb: np.ndarray, sequence_dir: Path | None = None, sequence: str = ""
) -> np.ndarray | None:
    """The cable prior of one target image from a source (module docstring).

    Parameters
    ----------
    source : str
        ``"none"``, ``"model"``, ``"truth"``, a prior file, or a folder of
        ``<sequence>.png|.npy``.
    target_rgb : (H, W, 3) uint8
        The target image (the model's input; its size is the prior's).
    sequence_dir : Path, optional
        The sequence folder (``"truth"`` reads its ground truth).
    sequence : str
        The sequence name (a folder source looks it up).

    Returns
    -------
    (H, W) float32 in [0, 1], or None for ``"none"``.
    """
    source = check_prior_source(source)
    shape = np.asarray(target_rgb).shape[:2]
    if source == "none":
        return None
    if source == "model":
        return model_prior(target_rgb)
    if source == "truth":
        if sequence_dir is None:
            raise InputError("--prior truth: needs the sequence folder")
        return truth_prior(sequence_dir, shape)
    path = Path(source)
    if path.is_dir():
        return read_prior_file(prior_file_in(path, sequence), shape)
    return read_prior_file(path, shape)




def prior_keeps_mcor(
    result: SegmentationResult, mcor_config: SegmentationConfig
) -> tuple[bool, int, float]:
    """Whether a result's prior keeps enough of MCor's union to be trusted.

    Parameters
    ----------
    result : SegmentationResult
        With its ``prior`` set; its ``config.prior_min`` is the gate.
    mcor_config : SegmentationConfig
        MCor's thresholds (``c0_min``, ``r2_min``).

    Returns
    -------
    (keeps, pixels, share): False when MCor's union has at least
    :data:`PRIOR_KEPT_MIN_PIXELS` px and the prior keeps less than
    :data:`PRIOR_KEPT_MIN` of them; the union's size; the share kept (1.0 for an
    empty union or no prior).
    """
    if result.prior is None:
        return True, 0, 1.0
    covered = union(result.votes("mcor", mcor_config))
    pixels = int(covered.sum())
    if pixels == 0:
        return True, 0, 1.0
    gate = np.asarray(result.prior) > np.float32(result.config.prior_min)
    share = float((covered & gate).sum() / pixels)
    return not (pixels >= PRIOR_KEPT_MIN_PIXELS and share < PRIOR_KEPT_MIN), pixels, share

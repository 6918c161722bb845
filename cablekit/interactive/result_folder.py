"""The segmentation result folder written by ``cablekit segment`` (read and write).

This on-disk format lives next to the types it stores (:mod:`cablekit.interactive.result`,
:mod:`cablekit.interactive.config`) rather than in :mod:`cablekit.io`: the format
is the serialised form of :class:`~cablekit.interactive.SegmentationResult` (it
needs the result and config types and the mask thresholds of the methods), while
``io`` sits above ``interactive`` in the design's layer order and must not
import it. Moving the types down instead would have put an algorithm's
config and its threshold logic below the flow and sequence readers. The file
handling itself (image codecs, atomic replacement, JSON) is still
:mod:`cablekit.io`'s, imported from here.

Layout (``A`` = action id, two digits or more)::

    <out>/
      result.json              parameters, per-action counts, timings (below)
      action_AA.npz            float images of action A, lossless (numpy .npz, deflate):
                               c0, c1, r2, flow_std, mseg_count, each (H, W) float32,
                               NaN where undefined; plus indices (N_a,) int64 and, when
                               samples were excluded (arm masks, photometric check),
                               valid_count (H, W) float32, N_a(p)
      mask_action_AA.png       M_a of the chosen method, 8-bit 0 / 255
      votes.npz                V(p) = sum_a M_a(p), the vote counts: ``votes`` (H, W) uint16
      votes.png                the votes for viewing: a colour per count, with a colour bar
                               and a title (a picture, zoomed; the counts are votes.npz)
      overlay.png              the target image with the votes in a contrasting colour,
                               titled, with a legend (optional; written by the command)
      prior.npz                the cable prior of the target image, ``prior`` (H, W)
                               float32 in [0, 1] (only when the result has one)

``result.json`` keys: ``format`` (``"cablekit-segmentation"``), ``version`` (1),
``sequence``, ``image_size`` ([w, h]), ``target_index``, ``method``,
``flow``, ``depth_mode``, ``parameters`` (every field of
:class:`~cablekit.interactive.SegmentationConfig`), ``actions`` (list of
``{action, n_samples, file, mask, mask_pixels}``), ``votes``
(``{file, max, union_pixels, intersection_pixels}``), ``timings``
(seconds per stage and frames/s), ``prior`` (``{source, file}``: where the
cable prior came from, ``"none"`` and no file without one) and ``extra``
(anything the writer adds); ``cablekit replay`` adds ``replay``
(:meth:`~cablekit.interactive.replay.ReplayReport.to_dict`: frames behind per
action, the latency after the target image).

Every float image of every method is stored, so thresholds can be searched
later (``--method`` only chooses which masks are drawn). The folder is written
under a temporary name and renamed into place when complete.
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.display import votes_picture
from cablekit.interactive.result import (
    METHODS,
    ActionResult,
    SegmentationResult,
    StageTimings,
    intersection,
    union,
    vote_image,
)
from cablekit.io.images import (
    _imread,
    check_output_folder,
    output_folder,
    read_mask,
    write_image_rgb,
    write_mask,
)
from cablekit.io.jsonio import read_json, write_json

RESULT_FILE = "result.json"
RESULT_FORMAT = "cablekit-segmentation"
RESULT_VERSION = 1
VOTES_FILE = "votes.png"
#: The vote counts themselves (``votes.png`` is scaled for viewing).
VOTES_COUNTS_FILE = "votes.npz"
OVERLAY_FILE = "overlay.png"
PRIOR_FILE = "prior.npz"
#: The keys of ``result.json`` the format defines (``sections`` add others).
RESULT_KEYS = frozenset(
    {"format", "version", "sequence", "image_size", "target_index", "method", "flow"}
    | {"depth_mode", "parameters", "actions", "votes", "overlay", "timings", "prior", "extra"}
)


def action_file(action: int) -> str:
    """``action_AA.npz``: the float images of one action."""
    return f"action_{int(action):02d}.npz"


def mask_file(action: int) -> str:
    """``mask_action_AA.png``: the mask of one action."""
    return f"mask_action_{int(action):02d}.png"


def write_action_images(path: Path, result: ActionResult) -> None:
    """Write one action's float images losslessly (compressed ``.npz``, float32)."""
    arrays = {name: np.asarray(getattr(result, name), np.float32) for name in ActionResult.IMAGES}
    arrays["indices"] = np.asarray(result.indices, np.int64)
    if result.valid_count is not None:
        arrays["valid_count"] = np.asarray(result.valid_count, np.float32)
    with open(path, "wb") as fh:
        np.savez_compressed(fh, **arrays)


def read_action_images(path: Path, action: int, n_samples: int) -> ActionResult:
    """Read one ``action_AA.npz`` back into an :class:`ActionResult`."""
    try:
        with np.load(path, allow_pickle=False) as data:
            images = {name: data[name].astype(np.float32) for name in ActionResult.IMAGES}
            indices = tuple(int(i) for i in data["indices"]) if "indices" in data else ()
            valid = data["valid_count"].astype(np.float32) if "valid_count" in data else None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        # a truncated or corrupt .npz: BadZipFile, zlib.error, EOFError
        raise FormatError(f"{path}: not a cablekit action image file ({exc})") from None
    shapes = {a.shape for a in images.values()} | ({valid.shape} if valid is not None else set())
    if len(shapes) != 1 or len(next(iter(shapes))) != 2:
        raise FormatError(f"{path}: expected (H, W) images of one size, got {sorted(shapes)}")
    return ActionResult(
        action=action, n_samples=n_samples, indices=indices, valid_count=valid, **images
    )


def check_result_directory(directory: Path) -> None:
    """Raise :class:`InputError` unless ``directory`` can receive a result folder.

    It may be missing, empty, or an older result (it is then replaced); a file
    or a folder holding anything else is refused.
    """
    check_output_folder(directory, "segmentation")


def write_segmentation_result(
    directory: Path,
    result: SegmentationResult,
    method: str,
    overlay: np.ndarray | None = None,
    extra: dict | None = None,
    sections: dict | None = None,
) -> Path:
    """Write a result folder (module docstring): float images, masks, votes, overlay, JSON.

    Parameters
    ----------
    directory : Path
        The folder to create (an older result there is replaced).
    result : SegmentationResult
    method : str
        ``mcor``, ``mseg`` or ``flowstd``: which masks and votes to write;
        the thresholds are those of ``result.config``.
    overlay : (H, W, 3) uint8 RGB, optional
    extra : dict, optional
        JSON-serialisable additions stored under ``extra``.
    sections : dict, optional
        JSON-serialisable top-level blocks of ``result.json`` (``replay``); they may not
        replace a key of the format.

    Returns
    -------
    The folder path.
    """
    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if set(sections or {}) & RESULT_KEYS:
        raise InputError(f"sections: may not replace {sorted(set(sections) & RESULT_KEYS)}")
    directory = Path(directory)
    w, h = result.image_size
    with output_folder(directory, "segmentation") as tmp:
        masks = result.masks(method)
        votes = vote_image(masks, (h, w))
        actions = []
        for action, mask in zip(result.actions, masks, strict=True):
            write_action_images(tmp / action_file(action.action), action)
            write_mask(tmp / mask_file(action.action), mask)
            actions.append(
                {
                    "action": action.action,
                    "n_samples": action.n_samples,
                    "indices": list(action.indices),
                    "file": action_file(action.action),
                    "mask": mask_file(action.action),
                    "mask_pixels": int(mask.sum()),
                }
            )
        write_votes(tmp, votes, len(masks), method)
        if result.prior is not None:
            with open(tmp / PRIOR_FILE, "wb") as fh:
                arrays = {"prior": np.asarray(result.prior, np.float32)}
                if result.target_image is not None:
                    arrays["target_image"] = np.asarray(result.target_image, np.uint8)
                np.savez_compressed(fh, **arrays)
        if overlay is not None:
            write_image_rgb(tmp / OVERLAY_FILE, overlay)
        cfg = result.config
        doc = {
            "format": RESULT_FORMAT,
            "version": RESULT_VERSION,
            "sequence": result.sequence,
            "image_size": list(result.image_size),
            "target_index": result.target_index,
            "method": method,
            "flow": result.flow,
            "depth_mode": result.depth_mode,
            "parameters": cfg.to_dict() if hasattr(cfg, "to_dict") else {},
            "actions": actions,
            "votes": {
                "file": VOTES_FILE,
                "max": int(votes.max(initial=0)),
                "union_pixels": int(union(votes).sum()),
                "intersection_pixels": int(intersection(votes, len(masks)).sum()),
            },
            "overlay": OVERLAY_FILE if overlay is not None else None,
            "timings": result.timings.to_dict(),
            "prior": {
                "source": result.prior_source if result.prior is not None else "none",
                "file": PRIOR_FILE if result.prior is not None else None,
            },
            **(sections or {}),
            "extra": extra or {},
        }
        write_json(tmp / RESULT_FILE, doc, indent=2)
    return directory


def write_votes(directory: Path, votes: np.ndarray, n_actions: int, method: str = "") -> None:
    """Write the vote counts (``votes.npz``) and their picture (``votes.png``) into a folder.

    Parameters
    ----------
    directory : Path
    votes : (H, W) int
        V(p), the number of actions whose mask holds p.
    n_actions : int
        The count drawn brightest in the picture (every action voted).
    method : str
        The method whose masks voted, named in the picture's title.
    """
    counts = np.clip(np.asarray(votes), 0, np.iinfo(np.uint16).max).astype(np.uint16)
    with open(Path(directory) / VOTES_COUNTS_FILE, "wb") as fh:
        np.savez_compressed(fh, votes=counts)
    write_image_rgb(Path(directory) / VOTES_FILE, votes_picture(counts, n_actions, method))


def read_votes(directory: Path) -> np.ndarray:
    """The (H, W) uint16 vote counts of a result folder.

    Results written before ``votes.npz`` existed hold the counts in ``votes.png``.
    """
    path = Path(directory) / VOTES_COUNTS_FILE
    if not path.is_file():
        image = _imread(Path(directory) / VOTES_FILE, cv2.IMREAD_UNCHANGED)
        if image.ndim != 2:
            raise FormatError(f"{directory / VOTES_FILE}: expected a single-channel vote PNG")
        return image.astype(np.uint16)
    try:
        with np.load(path) as data:
            votes = data["votes"]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, zlib.error, EOFError) as exc:
        raise FormatError(f"{path}: not a vote file ({type(exc).__name__})") from None
    if votes.ndim != 2:
        raise FormatError(f"{path}: expected (H, W) vote counts, got shape {votes.shape}")
    return votes.astype(np.uint16)


def read_result_json(directory: Path) -> dict:
    """The parsed and checked ``result.json`` of a result folder.

    Raises
    ------
    FormatError
        When the file is missing, not JSON, of another format or of a newer version.
    """
    path = Path(directory) / RESULT_FILE
    if not path.is_file():
        raise FormatError(f"{directory}: not a segmentation result ({RESULT_FILE} is missing)")
    doc = read_json(path)
    if not isinstance(doc, dict) or doc.get("format") != RESULT_FORMAT:
        raise FormatError(f"{path}: expected format {RESULT_FORMAT!r}")
    if int(doc.get("version", 0)) > RESULT_VERSION:
        raise FormatError(f"{path}: version {doc.get('version')} is newer than {RESULT_VERSION}")
    return doc


def read_segmentation_result(directory: Path) -> SegmentationResult:
    """Read a result folder written by :func:`write_segmentation_result`.

    Raises
    ------
    FormatError
        Missing or malformed ``result.json`` or action image files.
    """
    directory = Path(directory)
    doc = read_result_json(directory)
    try:
        actions = [
            read_action_images(directory / a["file"], int(a["action"]), int(a["n_samples"]))
            for a in doc["actions"]
        ]
        w, h = (int(v) for v in doc["image_size"])
    except (KeyError, TypeError, ValueError) as exc:
        raise FormatError(f"{directory / RESULT_FILE}: missing or bad key ({exc})") from None
    for a in actions:
        if a.shape != (h, w):
            raise FormatError(
                f"{directory}: action {a.action} images are {a.shape}, expected {(h, w)}"
            )
    timings = doc.get("timings") or {}
    prior, prior_source, target_image = _read_prior(directory, doc, (h, w))
    return SegmentationResult(
        sequence=str(doc.get("sequence", "")),
        image_size=(w, h),
        actions=actions,
        config=SegmentationConfig.from_dict(doc.get("parameters") or {}),
        target_index=int(doc.get("target_index", -1)),
        depth_mode=str(doc.get("depth_mode", "gripper")),
        flow=str(doc.get("flow", "")),
        timings=StageTimings(
            read=float(timings.get("read_s") or 0.0),
            flow=float(timings.get("flow_s") or 0.0),
            correlation=float(timings.get("correlation_s") or 0.0),
            wall=float(timings.get("wall_s") or 0.0),
            frames=int(timings.get("frames") or 0),
            latency=float(timings.get("latency_s") or 0.0),
        ),
        prior=prior,
        prior_source=prior_source,
        target_image=target_image,
    )


def _read_prior(
    directory: Path, doc: dict, shape: tuple[int, int]
) -> tuple[np.ndarray | None, str, np.ndarray | None]:
    """The stored cable prior, its source and the target image kept beside it
    (None, "none", None when the folder has none; the image is optional)."""
    info = doc.get("prior")
    if not isinstance(info, dict) or not info.get("file"):
        return None, "none", None
    path = Path(directory) / str(info["file"])
    try:
        with np.load(path, allow_pickle=False) as data:
            prior = data["prior"].astype(np.float32)
            image = data["target_image"] if "target_image" in data.files else None
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        raise FormatError(f"{path}: not a cablekit prior file ({exc})") from None
    if prior.shape != shape:
        raise FormatError(f"{path}: prior is {prior.shape}, expected {shape}")
    if image is not None and (image.shape != (*shape, 3) or image.dtype != np.uint8):
        raise FormatError(
            f"{path}: target_image is {image.dtype} {image.shape}, expected uint8 {(*shape, 3)}"
        )
    return prior, str(info.get("source", "")), image


def read_action_masks(directory: Path) -> list[np.ndarray]:
    """The stored per-action masks (of the method the folder was written with)."""
    doc = read_result_json(directory)
    return [read_mask(Path(directory) / a["mask"]) for a in doc["actions"]]

"""Multi-view input folders (images + cameras JSON) and reconstruction outputs.

Input folder of ``cablekit reconstruct INPUT_DIR``::

    INPUT_DIR/
      cameras.json
      <image files>          PNG or JPEG colour images, paths as named in cameras.json
      <mask files>           optional PNG cable masks (> 0 = cable)

``cameras.json``::

    {
      "format": "cablekit-multiview",
      "version": 1,
      "intrinsics": {                              # shared by all views (optional when
        "camera_matrix": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]],   # every view has its own)
        "width": 640, "height": 480,
        "distortion": [k1, k2, p1, p2, k3]         # optional, OpenCV model, zeros
      },
      "cable_color": [200, 40, 40],                # optional: RGB of the cable for the colour
      "color_tolerance": 80,                       #   threshold (--masks colour) of views
                                                   #   without a mask; by default those views
                                                   #   get the learned mask
      "views": [
        {
          "image": "images/view_000.png",          # relative to INPUT_DIR
          "mask": "masks/view_000.png",            # optional
          "world_T_camera": [[...4 rows...]],      # camera-to-world pose, metres; camera
                                                   #   looks along +z, x right, y down
          "held_out": false                        # optional: true = only for checking
        }                                          #   (not used to reconstruct)
      ],                                           # a view may also carry camera_matrix,
                                                   #   width, height, distortion
      "ground_truth_centerline": [[x, y, z], ...]  # optional, metres, ordered
    }

Views larger than :data:`MAX_VIEW_PIXELS` (4.2 megapixels, 2048x2048) are
reduced to that size on reading, cameras with them (``MultiviewCapture.reduced``
lists them; ``cablekit reconstruct`` warns): the reconstruction's time and
memory grow with the pixels, and a 15-view capture of 12-megapixel views would
otherwise take minutes and several GB.

Every problem is reported as a :class:`~cablekit.errors.FormatError` naming the
file and the key. Output folders are written under a temporary name and
renamed when complete (:func:`cablekit.io.images.output_folder`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cablekit.camera import Camera
from cablekit.errors import CablekitError, FormatError
from cablekit.io.images import (
    output_folder,
    read_image_rgb,
    read_mask,
    write_image_rgb,
    write_mask,
)
from cablekit.io.jsonio import finite_array, read_json, write_json

CAMERAS_FILE = "cameras.json"
FORMAT_NAME = "cablekit-multiview"
FORMAT_VERSION = 1
RESULT_FILE = "reconstruction.json"


@dataclass
class MultiviewCapture:
    """Views of one cable: images, optional masks, calibrated cameras.

    Attributes
    ----------
    cameras : list of Camera
        One per view, with its pose (``world_T_camera``).
    images : list of (H, W, 3) uint8 arrays, RGB.
    masks : list of (H, W) bool arrays or None
        Cable mask per view, None where the colour threshold is to be used.
    held_out : (n,) bool array
        Views kept for checking only.
    cable_color : (3,) tuple of int or None
        RGB of the cable for the colour threshold.
    color_tolerance : float
    ground_truth : (M, 3) float array or None
        True centre line, metres.
    missing_masks : tuple of Path
        Mask files ``cameras.json`` names that do not exist; those views have no
        mask (None), as if none were named.
    reduced : dict of int to (int, int)
        Views reduced on reading (above :data:`MAX_VIEW_PIXELS`): their size
        ``(width, height)`` in the files; ``cameras`` and ``images`` hold the reduced ones.
    """

    cameras: list[Camera]
    images: list[np.ndarray]
    masks: list[np.ndarray | None]
    held_out: np.ndarray
    cable_color: tuple[int, int, int] | None = None
    color_tolerance: float = 80.0
    ground_truth: np.ndarray | None = None
    missing_masks: tuple[Path, ...] = ()
    reduced: dict[int, tuple[int, int]] = field(default_factory=dict)


#: Most pixels a view keeps on reading (:func:`read_multiview`); larger ones are reduced.
MAX_VIEW_PIXELS = 2048 * 2048


def reduce_view(
    camera: Camera, image: np.ndarray, mask: np.ndarray | None, max_pixels: int
) -> tuple[Camera, np.ndarray, np.ndarray | None]:
    """The view resized (area averaging) to at most ``max_pixels``; unchanged when it fits.

    The camera is resized with it (:meth:`~cablekit.camera.Camera.resized`, pixel
    centres kept); a mask pixel stays cable where most of its area was.
    """
    import cv2

    w, h = camera.width, camera.height
    if w * h <= max_pixels:
        return camera, image, mask
    scale = math.sqrt(max_pixels / (w * h))
    size = (max(1, int(w * scale)), max(1, int(h * scale)))
    image = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    if mask is not None:
        mask = cv2.resize(mask.astype(np.float32), size, interpolation=cv2.INTER_AREA) >= 0.5
    return camera.resized(*size), image, mask


def _number(data: dict, key: str, default: float, where: str, integer: bool = False) -> float:
    """``data[key]`` as a finite number (bool and strings refused), or ``default`` when absent."""
    value = data.get(key, default)
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    try:
        ok = ok and math.isfinite(float(value))  # float(10**400) raises OverflowError
    except OverflowError:
        ok = False
    if not ok or (integer and float(value) != int(value)):
        kind = "an integer" if integer else "a finite number"
        raise FormatError(f"{where} {key}: expected {kind}, got {value!r}")
    return int(value) if integer else float(value)


def _flag(data: dict, key: str, where: str) -> bool:
    """``data[key]`` as a JSON boolean (False when absent)."""
    value = data.get(key, False)
    if not isinstance(value, bool):
        raise FormatError(f"{where} {key}: expected true or false, got {value!r}")
    return value


def _pose(value: object, where: str) -> np.ndarray:
    T = finite_array(value, (4, 4), where)
    R = T[:3, :3]
    rotation = np.abs(R).max() <= 1.0 + 1e-4  # checked first: R @ R.T could overflow
    if not (rotation and np.allclose(R @ R.T, np.eye(3), atol=1e-4)) or np.linalg.det(R) < 0:
        raise FormatError(f"{where}: the rotation part is not a rotation (orthonormal, det +1)")
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise FormatError(f"{where}: the last row must be [0, 0, 0, 1]")
    if np.abs(T[:3, 3]).max() > MAX_COORDINATE_M:
        raise FormatError(
            f"{where}: position {T[:3, 3].tolist()} is more than {MAX_COORDINATE_M:g} m out "
            "(expected metres)"
        )
    return T


def _camera(intr: dict, pose: np.ndarray, where: str) -> Camera:
    try:
        camera = Camera.from_dict({**intr, "world_T_camera": pose})
    except CablekitError as exc:
        raise FormatError(f"{where}: {exc}") from None
    problem = intrinsics_problem(camera)
    if problem is not None:
        raise FormatError(f"{where} camera_matrix: not a real camera: {problem}")
    problem = distortion_problem(camera)
    if problem is not None:
        raise FormatError(
            f"{where} distortion {camera.distortion.tolist()}: no real lens: {problem}"
        )
    return camera


#: Most views a capture may have (the study goes up to 100).
MAX_VIEWS = 200
#: Largest image side, pixels (as in a sequence's actions file).
MAX_SIDE = 65535
#: Largest camera position or ground-truth coordinate, metres (beyond it: a unit error).
MAX_COORDINATE_M = 1000.0
#: Focal lengths in this range of the image's longer side: fields of view from about
#: 160 degrees down to half a degree.
FOCAL_RANGE = (0.1, 100.0)
#: Largest ratio of the two focal lengths (pixel aspect), and largest skew over fx.
MAX_ASPECT, MAX_SKEW = 3.0, 0.1
#: Largest colour distance of the threshold (the diagonal of the RGB cube).
MAX_COLOR_TOLERANCE = 255.0 * math.sqrt(3.0)


def intrinsics_problem(camera: Camera) -> str | None:
    """Why the camera matrix cannot be a real camera's for its image size, or None.

    Focal lengths in :data:`FOCAL_RANGE` times the longer image side, their
    ratio at most :data:`MAX_ASPECT`, skew at most :data:`MAX_SKEW` of ``fx``,
    the principal point inside the image and the last row ``[0, 0, 1]``.
    """
    K, side = camera.K, max(camera.width, camera.height)
    low, high = FOCAL_RANGE
    if not (low * side <= camera.fx <= high * side and low * side <= camera.fy <= high * side):
        return (
            f"focal lengths {camera.fx:g}, {camera.fy:g} px are outside {low:g}..{high:g} times "
            f"the image's {side} px"
        )
    if max(camera.fx, camera.fy) > MAX_ASPECT * min(camera.fx, camera.fy):
        return f"the focal lengths differ more than {MAX_ASPECT:g} times"
    if abs(K[0, 1]) > MAX_SKEW * camera.fx or K[1, 0] != 0 or not np.allclose(K[2], [0, 0, 1]):
        return "expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with a small skew s"
    if not (-0.5 <= K[0, 2] <= camera.width - 0.5 and -0.5 <= K[1, 2] <= camera.height - 0.5):
        return f"the principal point ({K[0, 2]:g}, {K[1, 2]:g}) is outside the image"
    return None


#: Largest radial magnification (or its inverse) a lens may have over the image.
MAX_RADIAL_SCALE = 3.0
#: Largest tangential coefficient ``|p1|``, ``|p2|`` (real lenses: below 0.01).
MAX_TANGENTIAL = 0.1


def distortion_problem(camera: Camera) -> str | None:
    """Why the camera's lens model cannot be a real lens over its image, or None.

    The radial part ``r (1 + k1 r^2 + k2 r^4 + k3 r^6)`` must grow monotonically
    from the image centre until it reaches the image corners (so every pixel has
    one ray), and scale radii by between 1/:data:`MAX_RADIAL_SCALE` and
    :data:`MAX_RADIAL_SCALE` on the way; the tangential coefficients must be at
    most :data:`MAX_TANGENTIAL`. A model outside these bounds sends projected
    points millions of pixels away, and the reconstruction's work with them.
    """
    k1, k2, p1, p2, k3 = camera.distortion
    if max(abs(p1), abs(p2)) > MAX_TANGENTIAL:
        return f"tangential coefficients above {MAX_TANGENTIAL}"
    K = camera.K
    corners = np.array(
        [[0, 0], [camera.width, 0], [0, camera.height], [camera.width, camera.height]]
    )
    reach = float(
        np.max(np.hypot((corners[:, 0] - K[0, 2]) / K[0, 0], (corners[:, 1] - K[1, 2]) / K[1, 1]))
    )
    r = np.linspace(0.0, MAX_RADIAL_SCALE * reach, 4001)[1:]
    r2 = r * r
    scale = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    slope = 1.0 + r2 * (3.0 * k1 + r2 * (5.0 * k2 + r2 * 7.0 * k3))
    inside = np.flatnonzero(r * scale >= reach)
    end = int(inside[0]) + 1 if inside.size else len(r)
    if np.any(slope[:end] <= 0.0):
        return "the radial distortion folds back before the image corners (not invertible)"
    if not inside.size or scale[:end].min() < 1.0 / MAX_RADIAL_SCALE:
        return f"it shrinks radii more than {MAX_RADIAL_SCALE:g} times within the image"
    if scale[:end].max() > MAX_RADIAL_SCALE:
        return f"it stretches radii more than {MAX_RADIAL_SCALE:g} times within the image"
    return None


def _file(directory: Path, name: object, where: str) -> Path:
    if not isinstance(name, str) or not name:
        raise FormatError(f"{where}: expected a file name relative to {directory}")
    path = directory / name
    if not path.is_file():
        raise FormatError(f"{where}: file {path} does not exist")
    return path


def _load_cameras_json(directory: Path) -> dict:
    path = directory / CAMERAS_FILE
    if not directory.is_dir():
        raise FormatError(f"{directory}: not a folder")
    if not path.is_file():
        raise FormatError(
            f"{directory}: no {CAMERAS_FILE} (see cablekit.io.multiview for the format)"
        )
    data = read_json(path)
    if not isinstance(data, dict):
        raise FormatError(f"{path}: expected a JSON object at the top level")
    if data.get("format", FORMAT_NAME) != FORMAT_NAME:
        raise FormatError(f"{path}: format is {data.get('format')!r}, expected {FORMAT_NAME!r}")
    version = _number(data, "version", FORMAT_VERSION, str(path), integer=True)
    if version > FORMAT_VERSION:
        raise FormatError(f"{path}: version {data.get('version')} is newer than {FORMAT_VERSION}")
    if version < 1:
        raise FormatError(
            f"{path} version: expected 1..{FORMAT_VERSION}, got {data.get('version')}"
        )
    if not isinstance(data.get("views"), list) or not data["views"]:
        raise FormatError(f"{path}: 'views' must be a non-empty list")
    if len(data["views"]) > MAX_VIEWS:
        raise FormatError(
            f"{path}: {len(data['views'])} views, more than reconstruct takes ({MAX_VIEWS}; about "
            "a third of a second each): choose a subset"
        )
    return data


def read_multiview(directory: Path, max_view_pixels: int = MAX_VIEW_PIXELS) -> MultiviewCapture:
    """Read and validate a multi-view input folder (format in the module docstring).

    Views of more than ``max_view_pixels`` pixels are reduced to that size as
    they are read (:func:`reduce_view`, listed in ``MultiviewCapture.reduced``).

    Raises
    ------
    FormatError
        For a missing or malformed ``cameras.json``, a missing image or mask, an
        image whose size differs from its camera's, or fewer than 2 views to use.
    """
    directory = Path(directory)
    data = _load_cameras_json(directory)
    path = directory / CAMERAS_FILE
    shared = data.get("intrinsics")
    if shared is not None and not isinstance(shared, dict):
        raise FormatError(f"{path} intrinsics: expected an object")
    cameras, images, masks, held, missing = [], [], [], [], []
    reduced: dict[int, tuple[int, int]] = {}
    for i, view in enumerate(data["views"]):
        where = f"{path} views[{i}]"
        if not isinstance(view, dict):
            raise FormatError(f"{where}: expected an object")
        if "world_T_camera" not in view:
            raise FormatError(f"{where}: missing key 'world_T_camera'")
        intr = dict(shared or {})
        intr.update(
            {k: view[k] for k in ("camera_matrix", "width", "height", "distortion") if k in view}
        )
        for key in ("width", "height"):
            if key in intr:
                side = _number(intr, key, 0, f"{where} (or intrinsics)", integer=True)
                if not 1 <= side <= MAX_SIDE:
                    raise FormatError(
                        f"{where} (or intrinsics) {key}: expected 1..{MAX_SIDE} px, got {intr[key]}"
                    )
        camera = _camera(intr, _pose(view["world_T_camera"], f"{where} world_T_camera"), where)
        image_path = _file(directory, view.get("image"), f"{where} image")
        image = read_image_rgb(image_path)
        if image.shape[:2] != (camera.height, camera.width):
            raise FormatError(
                f"{image_path}: image is {image.shape[1]}x{image.shape[0]}, the camera of "
                f"views[{i}] is {camera.width}x{camera.height}"
            )
        mask = None
        named = view.get("mask")
        if isinstance(named, str) and named and not (directory / named).exists():
            missing.append(directory / named)  # masks are optional: the view gets none
        elif named is not None:
            mask_path = _file(directory, named, f"{where} mask")
            mask = read_mask(mask_path)
            if mask.shape != image.shape[:2]:
                raise FormatError(f"{mask_path}: mask size differs from the image's")
        if camera.width * camera.height > max_view_pixels:
            reduced[i] = (camera.width, camera.height)
            camera, image, mask = reduce_view(camera, image, mask, max_view_pixels)
        cameras.append(camera)
        images.append(image)
        masks.append(mask)
        held.append(_flag(view, "held_out", where))
    held_out = np.asarray(held, dtype=bool)
    if (~held_out).sum() < 2:
        raise FormatError(
            f"{path}: need at least 2 views that are not held out, got {(~held_out).sum()}"
        )
    color = data.get("cable_color")
    if color is not None:
        rgb = finite_array(color, (3,), f"{path} cable_color")
        if np.any(rgb < 0) or np.any(rgb > 255):
            raise FormatError(f"{path} cable_color: expected 3 values in 0..255, got {color!r}")
        color = tuple(int(c) for c in rgb)
    gt = data.get("ground_truth_centerline")
    if gt is not None:
        try:
            gt = np.asarray(gt, dtype=np.float64)
        except (TypeError, ValueError):
            gt = np.zeros((0,))
        if gt.ndim != 2 or gt.shape[1] != 3 or len(gt) < 2 or not np.all(np.isfinite(gt)):
            raise FormatError(f"{path} ground_truth_centerline: expected (M >= 2, 3) finite points")
        if np.abs(gt).max() > MAX_COORDINATE_M:
            raise FormatError(
                f"{path} ground_truth_centerline: points more than {MAX_COORDINATE_M:g} m out "
                "(expected metres)"
            )
    tolerance = _number(data, "color_tolerance", 80.0, str(path))
    if not 0 < tolerance <= MAX_COLOR_TOLERANCE:
        raise FormatError(
            f"{path} color_tolerance: expected a colour distance in (0, {MAX_COLOR_TOLERANCE:.0f}], "
            f"got {tolerance}"
        )
    return MultiviewCapture(
        cameras=cameras,
        images=images,
        masks=masks,
        held_out=held_out,
        cable_color=color,
        color_tolerance=tolerance,
        ground_truth=gt,
        missing_masks=tuple(missing),
        reduced=reduced,
    )


def write_multiview(directory: Path, capture: MultiviewCapture) -> None:
    """Write a capture as an input folder (``images/``, ``masks/``, ``cameras.json``), atomically."""
    n = len(capture.cameras)
    if len(capture.images) != n or len(capture.masks) != n or len(capture.held_out) != n:
        raise FormatError(f"{directory}: cameras, images, masks and held_out must have {n} entries")
    with output_folder(Path(directory), "multi-view input") as tmp:
        (tmp / "images").mkdir()
        views = []
        for i, (cam, image, mask) in enumerate(
            zip(capture.cameras, capture.images, capture.masks, strict=True)
        ):
            view = {
                "image": f"images/view_{i:03d}.png",
                "world_T_camera": cam.world_T_camera.tolist(),
            }
            write_image_rgb(tmp / view["image"], image)
            if mask is not None:
                (tmp / "masks").mkdir(exist_ok=True)
                view["mask"] = f"masks/view_{i:03d}.png"
                write_mask(tmp / view["mask"], mask)
            if capture.held_out[i]:
                view["held_out"] = True
            if i and not _same_intrinsics(cam, capture.cameras[0]):
                view.update(cam.intrinsics_dict())
            views.append(view)
        data = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "intrinsics": capture.cameras[0].intrinsics_dict(),
            "views": views,
        }
        if capture.cable_color is not None:
            data["cable_color"] = list(capture.cable_color)
            data["color_tolerance"] = capture.color_tolerance
        if capture.ground_truth is not None:
            data["ground_truth_centerline"] = np.asarray(capture.ground_truth).tolist()
        write_json(tmp / CAMERAS_FILE, data)


def _same_intrinsics(a: Camera, b: Camera) -> bool:
    return (
        a.width == b.width
        and a.height == b.height
        and np.array_equal(a.K, b.K)
        and np.array_equal(a.distortion, b.distortion)
    )


def write_ply_polyline(path: Path, points: np.ndarray) -> None:
    """Write ordered 3D points (metres) as an ASCII PLY polyline (vertices + edges)."""
    pts = np.asarray(points, dtype=np.float64)
    lines = [
        "ply",
        "format ascii 1.0",
        "comment cablekit cable centre line, metres",
        f"element vertex {len(pts)}",
        "property float x",
        "property float y",
        "property float z",
        f"element edge {max(len(pts) - 1, 0)}",
        "property int vertex1",
        "property int vertex2",
        "end_header",
    ]
    lines += [f"{x:.7f} {y:.7f} {z:.7f}" for x, y, z in pts]
    lines += [f"{i} {i + 1}" for i in range(len(pts) - 1)]
    Path(path).write_text("\n".join(lines) + "\n")


def read_ply_polyline(path: Path) -> np.ndarray:
    """Read the vertices of a PLY written by :func:`write_ply_polyline`, ``(N, 3)``."""
    try:
        text = Path(path).read_text().splitlines()
        n = int(next(line for line in text if line.startswith("element vertex")).split()[2])
        start = text.index("end_header") + 1
        return np.array([[float(v) for v in line.split()] for line in text[start : start + n]])
    except (OSError, StopIteration, ValueError, IndexError):
        raise FormatError(f"{path}: not a cablekit PLY polyline") from None


def check_output_location(directory: Path, what: str) -> None:
    """Refuse an output folder that cannot be written, before any work is done.

    On top of :func:`cablekit.io.check_output_folder` (an existing file, or a
    folder cablekit did not write), the nearest existing parent must be a
    writable folder (not a file, not read-only).

    Raises
    ------
    InputError
    """
    import os

    from cablekit.errors import InputError
    from cablekit.io.images import check_output_folder

    directory = Path(directory)
    check_output_folder(directory, what)
    parent = directory.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{directory}: cannot be created, {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{directory}: cannot be created, {parent} is not writable")

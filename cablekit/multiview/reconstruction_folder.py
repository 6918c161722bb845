"""Reading the folder ``cablekit reconstruct INPUT_DIR --out DIR`` writes (viewers, exporters).

``DIR/reconstruction.json`` (the report: grasp, reprojection, views, the input
folder) and ``DIR/spline.json`` (degree, knots, control points, metres).
"""

from __future__ import annotations

from pathlib import Path

from cablekit.detect.spline import BSplineCurve
from cablekit.errors import CablekitError, FormatError
from cablekit.io.jsonio import read_json
from cablekit.io.multiview import RESULT_FILE

SPLINE_FILE = "spline.json"


def read_spline(directory: Path) -> BSplineCurve:
    """The 3D spline of a reconstruction folder."""
    path = Path(directory) / SPLINE_FILE
    data = read_json(path)
    if not isinstance(data, dict):
        raise FormatError(f"{path}: expected a JSON object")
    try:
        return BSplineCurve.from_dict(data)
    except CablekitError as exc:
        raise FormatError(f"{path}: {exc}") from None


def read_reconstruction_report(directory: Path) -> dict:
    """The parsed ``reconstruction.json`` of a reconstruction folder."""
    path = Path(directory) / RESULT_FILE
    data = read_json(path)
    if not isinstance(data, dict):
        raise FormatError(f"{path}: expected a JSON object")
    return data

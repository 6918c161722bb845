"""The oracle estimator: ground-truth flow read from a simulated sequence.

The simulator writes ``<sequence>/ground_truth/flow_DDDDDDDD.flo``, the exact
flow from the target image to image DDDDDDDD in the target frame. Running an
algorithm on it instead of an estimated flow tells the algorithm's own error
apart from the flow estimator's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.flow.base import check_image_pair, full_valid_mask
from cablekit.io import read_flo

#: Folder of a sequence holding the ground truth, and the flow file name pattern.
GROUND_TRUTH_DIR = "ground_truth"
FLOW_FILE = "flow_{index:08d}.flo"


def ground_truth_flow_path(sequence_dir: str | Path, index: int) -> Path:
    """``<sequence_dir>/ground_truth/flow_DDDDDDDD.flo`` of image ``index``."""
    return Path(sequence_dir) / GROUND_TRUTH_DIR / FLOW_FILE.format(index=int(index))


class OracleFlow:
    """Ground-truth flow of a simulated sequence, looked up by image index.

    Parameters
    ----------
    sequence_dir : str or Path
        The sequence folder (the one holding ``actions_gripper.json``).

    Notes
    -----
    Pixels the file marks unknown hold 0; :meth:`valid_mask` returns the
    validity of the most recently read file (all True before the first call).
    """

    name = "oracle"

    def __init__(self, sequence_dir: str | Path) -> None:
        self.sequence_dir = Path(sequence_dir)
        if not self.sequence_dir.is_dir():
            raise InputError(f"sequence_dir: {self.sequence_dir} is not a folder")
        self._valid: np.ndarray | None = None

    def read(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth ``(flow (H, W, 2) float32, valid (H, W) bool)`` of image ``index``."""
        path = ground_truth_flow_path(self.sequence_dir, index)
        if not path.is_file():
            raise FormatError(f"{path}: ground-truth flow file is missing")
        return read_flo(path)

    def __call__(
        self, target: np.ndarray, image: np.ndarray, *, index: int | None = None
    ) -> np.ndarray:
        """Ground-truth flow from ``target`` to image ``index``, ``(H, W, 2)`` float32."""
        target, image = check_image_pair(target, image)
        if index is None:
            raise InputError("index: the oracle flow needs the image's index in its sequence")
        flow, valid = self.read(index)
        if flow.shape[:2] != target.shape[:2]:
            raise FormatError(
                f"{ground_truth_flow_path(self.sequence_dir, index)}: flow is "
                f"{flow.shape[1]}x{flow.shape[0]}, the images are "
                f"{target.shape[1]}x{target.shape[0]}"
            )
        self._valid = valid
        return flow

    def valid_mask(self, height: int, width: int) -> np.ndarray:
        if self._valid is not None and self._valid.shape == (height, width):
            return self._valid.copy()
        return full_valid_mask(height, width)

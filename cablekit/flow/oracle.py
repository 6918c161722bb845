"""The oracle estimator: ground-truth flow read from a simulated sequence.

The simulator writes ``<sequence>/ground_truth/flow_DDDDDDDD.npz`` (compressed,
see :func:`cablekit.io.write_flow_npz`; older sequences hold
``flow_DDDDDDDD.flo``, read as well), the exact flow from the target image to
image DDDDDDDD in the target frame. Running an
algorithm on it instead of an estimated flow tells the algorithm's own error
apart from the flow estimator's.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.flow.base import check_image_pair, full_valid_mask
from cablekit.io import read_flow_file

#: Folder of a sequence holding the ground truth, and the flow file name patterns:
#: compressed (what the simulator writes) and Middlebury (older sequences, other tools).
GROUND_TRUTH_DIR = "ground_truth"
COMPRESSED_FLOW_FILE = "flow_{index:08d}.npz"
FLOW_FILE = "flow_{index:08d}.flo"


def ground_truth_flow_path(sequence_dir: str | Path, index: int) -> Path:
    """The ground-truth flow file of image ``index``: ``ground_truth/flow_DDDDDDDD.npz``,
    or the ``.flo`` when only that exists (the ``.npz`` name when neither does)."""
    folder = Path(sequence_dir) / GROUND_TRUTH_DIR
    compressed = folder / COMPRESSED_FLOW_FILE.format(index=int(index))
    middlebury = folder / FLOW_FILE.format(index=int(index))
    return middlebury if middlebury.is_file() and not compressed.is_file() else compressed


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
            raise FormatError(self._missing(index))
        return read_flow_file(path)

    def _missing(self, index: int) -> str:
        """Why the flow of image ``index`` is missing, and what to run instead."""
        folder = self.sequence_dir / GROUND_TRUTH_DIR
        have = sum(1 for p in folder.glob("flow_*") if p.suffix in (".npz", ".flo"))
        fix = "--flow oracle needs it for every image (cablekit simulate sequence --flow-every 1)"
        fix += "; --flow dis needs none"
        if not have:
            return f"{folder}: no ground-truth flow files; {fix}"
        return (
            f"{folder}: no ground-truth flow of image {index}: the sequence has it for "
            f"{have} images only (simulated with --flow-every above 1); {fix}"
        )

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

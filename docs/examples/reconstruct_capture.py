"""Recover a cable's 3D shape from calibrated wrist-camera views, from Python.

Usage::

    python docs/examples/reconstruct_capture.py CAPTURE OUT

CAPTURE is a folder with ``cameras.json``, ``images/`` and optionally ``masks/``
(views without a mask are segmented with the shipped learned model), as
``cablekit reconstruct`` reads it.
"""

import sys

from cablekit.evaluate.reconstruction import (
    capture_config,
    reconstruct_capture,
    write_reconstruction,
)
from cablekit.io.multiview import read_multiview
from cablekit.multiview.pipeline import ReconstructionConfig


def main(capture_dir: str, out: str) -> None:
    capture = read_multiview(capture_dir)
    config = capture_config(capture, ReconstructionConfig())
    found = reconstruct_capture(capture, config, capture_dir)
    report = found.report
    print(f"{len(capture.cameras)} views, reprojection mean {report['reprojection']['mean_px']:.2f} px")
    print("grasp position [m]:", report["grasp"]["position"])
    write_reconstruction(out, capture, found, figures=False)  # spline.json, centerline.ply, ...


if __name__ == "__main__":
    main(*sys.argv[1:3])

"""Rerun logging of everything cablekit reads or writes (``cablekit view``).

:func:`kind_of` tells what a path holds; :func:`view_path` logs it to a Rerun
recording saved as an ``.rrd`` file (or streamed to a viewer).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from cablekit.errors import FormatError
from cablekit.viz.recording import finish, has_display, new_recording, rerun

KINDS = ("sequence", "segmentation", "exploration", "reconstruction")


def kind_of(path: Path) -> str:
    """``sequence``, ``segmentation``, ``exploration`` or ``reconstruction``.

    Raises
    ------
    FormatError
        When the folder is none of them.
    """
    from cablekit.interactive.result_folder import RESULT_FILE as SEGMENTATION_FILE
    from cablekit.io.cmcor import ACTIONS_FILE
    from cablekit.io.multiview import RESULT_FILE as RECONSTRUCTION_FILE

    path = Path(path)
    if not path.is_dir():
        raise FormatError(f"{path}: not a folder")
    if (path / ACTIONS_FILE).is_file():
        return "sequence"
    if (path / SEGMENTATION_FILE).is_file():
        return "segmentation"
    if (path / RECONSTRUCTION_FILE).is_file():
        return "reconstruction"
    if (path / "exploration").is_dir():
        return "exploration"
    raise FormatError(
        f"{path}: not a sequence (actions_gripper.json), segmentation result (result.json), "
        "reconstruction (reconstruction.json) or exploration (exploration/)"
    )


def view_path(
    path: Path,
    save: Path | None,
    sequence_dir: Path | None = None,
    progress: Callable[[int], None] | None = None,
) -> str:
    """Log what ``path`` holds to Rerun; returns its kind.

    Parameters
    ----------
    path : Path
        A sequence, segmentation result, exploration or reconstruction folder.
    save : Path or None
        The ``.rrd`` file to write; None streams to a spawned viewer.
    sequence_dir : Path or None
        For a segmentation result: its sequence, to show the target image too.
    progress : callable or None
        Called with the number of frames logged (sequences).
    """
    from cablekit.io import read_sequence

    kind = kind_of(path)
    rerun()
    rec = new_recording(Path(path).name, save)
    try:
        if kind == "sequence":
            from cablekit.viz.sequence import log_sequence

            log_sequence(rec, read_sequence(path), progress)
        elif kind == "segmentation":
            from cablekit.viz.segmentation import log_segmentation

            seq = read_sequence(sequence_dir) if sequence_dir is not None else None
            log_segmentation(rec, path, seq)
        elif kind == "exploration":
            from cablekit.viz.exploration import log_exploration

            log_exploration(rec, path)
        else:
            from cablekit.viz.reconstruction import log_reconstruction

            log_reconstruction(rec, path)
    finally:
        finish(rec)
    return kind


__all__ = ["KINDS", "has_display", "kind_of", "view_path"]

"""Claiming an output folder before any work: refuse what cablekit did not write.

A dataset-scale command (``evaluate``, ``explore``) writes many files into one
output folder and resumes from what it finds there. Before computing anything,
:func:`claim_output_folder` checks that the folder can be written (not a file,
not below a file, not in a read-only place, not a symlink loop) and that it is
missing, empty, or recognised as an output of the same kind; it then creates
the folder and its marker file, so a rerun recognises it. Anything else is
refused with a one-line :class:`~cablekit.errors.InputError` naming the option
and the path: cablekit never writes into, or deletes from, a folder it did not
write.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from cablekit.errors import InputError

#: Marker file name of an output folder of kind ``what`` (its content is the kind).
MARKER_PREFIX = ".cablekit-"


def marker_path(path: Path, what: str) -> Path:
    """The marker file of a ``what`` output folder: ``PATH/.cablekit-<what>``."""
    return Path(path) / f"{MARKER_PREFIX}{what}"


def is_marked(path: Path, what: str) -> bool:
    """Whether ``path`` holds the marker of a ``what`` output folder."""
    return marker_path(path, what).is_file()


def claim_output_folder(
    path: Path,
    option: str,
    what: str,
    recognised: Callable[[Path], bool] | None = None,
) -> Path:
    """Check, create and mark an output folder; raise before any work is done.

    Parameters
    ----------
    path : Path
        The output folder.
    option : str
        The option that named it, for the message (``"--out"``).
    what : str
        Kind of output (``"evaluation"``, ``"exploration"``): the marker's name.
    recognised : callable, optional
        ``recognised(path) -> bool`` for outputs written before markers existed.

    Returns
    -------
    Path, the folder (it exists and holds the marker when this returns).

    Raises
    ------
    InputError
        The path is a file, lies below a file, cannot be created or written, or is a
        non-empty folder that is not a cablekit ``what`` output.
    """
    path = Path(path)
    try:
        if path.exists() and not path.is_dir():
            raise InputError(f"{option}: {path} exists and is not a folder")
        if path.is_dir() and any(path.iterdir()):
            own = is_marked(path, what) or (recognised is not None and recognised(path))
            if not own:
                raise InputError(
                    f"{option}: {path} is not empty and is not a cablekit {what} output; "
                    "refusing to write into it (give a new or empty folder)"
                )
        path.mkdir(parents=True, exist_ok=True)
        marker = marker_path(path, what)
        if not marker.is_file():
            marker.write_text(f"{what}\n")
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise InputError(f"{option}: cannot write to {path} ({reason})") from None
    return path

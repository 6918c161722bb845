"""Output paths: checked before any work, and replaced only when cablekit wrote them.

One mechanism for every command that writes a result:

* :func:`check_output_path` runs first, before the computation: the path must
  not lie below a file, go through a symbolic-link loop or need a folder that
  cannot be written; an existing path must be of the right kind (folder or
  file) and be cablekit's own.
* A result **folder** is cablekit's own when it holds the ownership file
  :data:`OWNER_FILE` (written last, listing every file the folder received) of
  the same kind, and nothing the list does not name. A folder holding a file a
  user added (``R/notes.txt``), a real dataset, or any unrelated folder is
  refused, never replaced. An empty folder may be used.
* A result **file** (a PNG) is cablekit's own when it carries cablekit's PNG
  text chunk (:data:`PNG_OWNER_KEYWORD`), which every PNG cablekit writes has.

Errors are :class:`~cablekit.errors.InputError` with one line naming the
option, the path and the problem.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import socket
import struct
import zlib
from collections.abc import Callable
from pathlib import Path

from cablekit.errors import InputError

#: Hidden file in every result folder cablekit writes: its kind and the files it holds.
OWNER_FILE = ".cablekit-output.json"
#: Hidden file in every temporary folder cablekit makes (``.<name>.XXXX.tmp``): the
#: process that made it, so that a later run can tell a left-over of its own from a
#: folder someone else made, and from one a running cablekit still fills.
TEMPORARY_OWNER_FILE = ".cablekit-temporary.json"
TEMPORARY_KIND = "cablekit temporary folder"
#: Keyword of the PNG ``tEXt`` chunk cablekit adds to every PNG it writes.
PNG_OWNER_KEYWORD = b"Software"
PNG_OWNER_TEXT = b"cablekit"

_ADVICE = "remove it or choose another"


def _stat_problem(path: Path) -> str | None:
    """Why ``path`` cannot be looked at (a loop, a file above it), or None when it can."""
    try:
        os.stat(path)
    except FileNotFoundError:
        if os.path.islink(path):
            return "is a broken symbolic link"
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "goes through a symbolic-link loop"
        if exc.errno == errno.ENOTDIR:
            return f"lies below a file ({_file_above(path)})"
        return f"cannot be accessed ({exc.strerror})"
    return None


def _file_above(path: Path) -> Path:
    """The first ancestor of ``path`` that exists and is not a folder."""
    for parent in reversed(path.parents):
        if parent.exists() and not parent.is_dir():
            return parent
    return path


def _existing_ancestor(path: Path) -> Path:
    """The nearest ancestor of ``path`` that exists (``path`` itself excluded)."""
    for parent in path.parents:
        if parent.exists():
            return parent
    return Path(path.anchor or ".")


def _check_parent(path: Path, name: str) -> None:
    """Raise unless the folder that will receive ``path`` exists-or-can-be-made and is writable."""
    parent = _existing_ancestor(path.absolute())
    if not parent.is_dir():
        raise InputError(f"{name}: lies below a file ({parent})")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"{name}: folder {parent} is not writable")


def check_output_path(path: Path, kind: str, option: str = "--out", folder: bool = True) -> None:
    """Raise unless ``path`` may receive a cablekit result of ``kind``; call it before any work.

    Parameters
    ----------
    path : Path
        Where the result goes.
    kind : str
        What the result is (``segmentation``, ``simulated sequence``, ``flow images``), for
        the ownership check and the messages.
    option : str
        The command-line option that named ``path``, for the messages.
    folder : bool
        The result is a folder (True) or one PNG file (False).

    Raises
    ------
    InputError
        When the path lies below a file, goes through a symbolic-link loop, needs a
        read-only folder, is of the other kind (a file for a folder result or the
        reverse), or exists and was not written by cablekit as a ``kind``.
    """
    path = Path(path)
    name = f"{option} {path}" if option else str(path)
    problem = _stat_problem(path)
    if problem is not None:
        raise InputError(f"{name}: {problem}")
    _check_parent(path, name)
    if not path.exists():
        return
    if folder:
        if not path.is_dir():
            raise InputError(f"{name}: exists and is not a folder; {_ADVICE} {option or 'path'}")
        foreign = foreign_entry(path, kind)
        if foreign is not None:
            raise InputError(
                f"{name}: exists and {foreign}; refusing to replace it: "
                f"{_ADVICE} {option or 'path'}"
            )
    else:
        if path.is_dir():
            raise InputError(
                f"{name}: is a folder, expected a file name; {_ADVICE} {option or 'path'}"
            )
        if not is_cablekit_png(path):
            raise InputError(
                f"{name}: exists and was not written by cablekit; refusing to "
                f"replace it: {_ADVICE} {option or 'path'}"
            )


def check_output_location(path: Path, option: str = "--out") -> None:
    """Raise unless a new file or folder can be made at ``path`` (its ownership is not checked).

    For outputs with an ownership rule of their own (a bag, a recording): the
    path must not lie below a file, go through a symbolic-link loop or need a
    folder that cannot be written.
    """
    path = Path(path)
    name = f"{option} {path}" if option else str(path)
    problem = _stat_problem(path)
    if problem is not None:
        raise InputError(f"{name}: {problem}")
    _check_parent(path, name)


def check_output_root(path: Path, option: str = "--out") -> None:
    """Raise unless ``path`` can be a folder that results are added to (never replaced).

    For a dataset root or the demo's folder: it must be missing or a folder, and
    it (or the folder it will be made in) must be writable.
    """
    path = Path(path)
    name = f"{option} {path}" if option else str(path)
    problem = _stat_problem(path)
    if problem is not None:
        raise InputError(f"{name}: {problem}")
    if path.exists() and not path.is_dir():
        raise InputError(f"{name}: exists and is not a folder; {_ADVICE} {option or 'path'}")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise InputError(f"{name}: folder is not writable")
    else:
        _check_parent(path, name)


# --- result folders ---------------------------------------------------------------------


def _listing(directory: Path) -> list[str]:
    """Every file and empty folder below ``directory``, as sorted POSIX relative paths."""
    out: list[str] = []
    for root, dirs, files in os.walk(directory):
        rel = Path(root).relative_to(directory)
        for name in files:
            out.append((rel / name).as_posix())
        if not dirs and not files and rel != Path("."):
            out.append(rel.as_posix() + "/")
    return sorted(p for p in out if p not in (OWNER_FILE, TEMPORARY_OWNER_FILE))


def read_owner(directory: Path) -> dict | None:
    """The ownership record of a result folder, or None when it has none (or a broken one)."""
    try:
        data = json.loads((Path(directory) / OWNER_FILE).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return None
    if not isinstance(data, dict) or not isinstance(data.get("kind"), str):
        return None
    files = data.get("files")
    if not isinstance(files, list) or not all(isinstance(f, str) for f in files):
        return None
    return data


def foreign_entry(directory: Path, kind: str) -> str | None:
    """Why the existing folder ``directory`` is not a replaceable ``kind`` result, or None.

    None when it is empty, or holds :data:`OWNER_FILE` of ``kind`` and only the files
    listed there.
    """
    entries = _listing(directory)
    owner = read_owner(directory)
    if owner is None:
        if not entries:
            return None
        return f"was not written by cablekit (it holds {entries[0]})"
    if owner["kind"] != kind:
        return f"holds a cablekit {owner['kind']}, not a {kind}"
    listed = set(owner["files"])
    extra = [e for e in entries if e not in listed]
    if extra:
        return f"holds {extra[0]}, which cablekit did not write"
    return None


def remove_result(directory: Path, kind: str) -> None:
    """Delete the ``kind`` result folder ``directory`` (missing: nothing to do).

    Raises
    ------
    InputError
        When it holds anything cablekit did not write as that result
        (:func:`foreign_entry`); then nothing is deleted.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return
    check_removable(directory, kind)
    shutil.rmtree(directory)


def check_removable(directory: Path, kind: str) -> None:
    """Raise :class:`InputError` unless the folder ``directory`` holds only what cablekit
    wrote as a ``kind`` result (:func:`foreign_entry`)."""
    foreign = foreign_entry(directory, kind)
    if foreign is not None:
        raise InputError(f"{directory}: {foreign}; refusing to delete it")


def remove_cablekit_pngs(directory: Path) -> None:
    """Delete the PNGs cablekit wrote in ``directory`` (:func:`is_cablekit_png`), then the
    folder if that emptied it; every other file stays."""
    directory = Path(directory)
    if not directory.is_dir():
        return
    for path in directory.iterdir():
        if path.suffix == ".png" and path.is_file() and is_cablekit_png(path):
            path.unlink()
    if not any(directory.iterdir()):
        directory.rmdir()


def write_owner(directory: Path, kind: str) -> None:
    """Record in ``directory`` that cablekit wrote it as ``kind``, with every file it holds."""
    from cablekit import __version__

    data = {"cablekit": __version__, "kind": kind, "files": _listing(Path(directory))}
    (Path(directory) / OWNER_FILE).write_text(json.dumps(data, indent=1))


def claim_output_folder(
    path: Path,
    kind: str,
    option: str = "--out",
    recognised: Callable[[Path], bool] | None = None,
) -> Path:
    """Check, create and claim a folder that a command fills and resumes from; call it first.

    For dataset-scale outputs (``evaluate``, ``explore``) that gather files over
    several runs: the folder is never replaced, only added to, so it is claimed
    up front by :data:`OWNER_FILE` of ``kind`` (with an empty file list) and a
    rerun recognises it.

    Parameters
    ----------
    path : Path
        The output folder.
    kind : str
        Kind of output (``"evaluation"``, ``"exploration"``).
    option : str
        The option that named it, for the messages.
    recognised : callable, optional
        ``recognised(path) -> bool`` for outputs written before the ownership file existed.

    Returns
    -------
    Path, the folder (it exists and holds the ownership file when this returns).

    Raises
    ------
    InputError
        The path lies below a file, goes through a symbolic-link loop, cannot be
        created or written, is a file, or is a non-empty folder that is not a
        cablekit ``kind`` output.
    """
    path = Path(path)
    check_output_root(path, option)
    name = f"{option} {path}" if option else str(path)
    owner = read_owner(path) if path.is_dir() else None
    if owner is not None or (path.is_dir() and _listing(path)):
        own = (owner is not None and owner["kind"] == kind) or (
            owner is None and recognised is not None and recognised(path)
        )
        if not own:
            found = f"a cablekit {owner['kind']}" if owner else "files cablekit did not write"
            raise InputError(
                f"{name}: holds {found}, not a cablekit {kind} output; refusing to write "
                f"into it: {_ADVICE} {option or 'path'}"
            )
    try:
        path.mkdir(parents=True, exist_ok=True)
        if owner is None:
            from cablekit import __version__

            data = {"cablekit": __version__, "kind": kind, "files": []}
            (path / OWNER_FILE).write_text(json.dumps(data, indent=1))
    except OSError as exc:
        raise InputError(
            f"{name}: cannot write there ({exc.strerror or type(exc).__name__})"
        ) from None
    return path


# --- temporary folders ------------------------------------------------------------------


def mark_temporary(folder: Path) -> None:
    """Write :data:`TEMPORARY_OWNER_FILE` into the new temporary folder ``folder``."""
    data = {"kind": TEMPORARY_KIND, "pid": os.getpid(), "host": socket.gethostname()}
    (Path(folder) / TEMPORARY_OWNER_FILE).write_text(json.dumps(data))


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # another user's process, or an odd number: not provably gone
    return True


def is_abandoned_temporary(folder: Path) -> bool:
    """Whether ``folder`` is a temporary folder cablekit made and no running process owns.

    True only for a real folder (not a link) holding :data:`TEMPORARY_OWNER_FILE`
    written on this machine by a process that has ended (killed, crashed).
    """
    folder = Path(folder)
    if folder.is_symlink() or not folder.is_dir():
        return False
    try:
        data = json.loads((folder / TEMPORARY_OWNER_FILE).read_text())
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    if not isinstance(data, dict) or data.get("kind") != TEMPORARY_KIND:
        return False
    pid = data.get("pid")
    if not isinstance(pid, int) or isinstance(pid, bool) or pid <= 0:
        return False
    return data.get("host") == socket.gethostname() and not _process_alive(pid)


# --- result files (PNG) -----------------------------------------------------------------


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def mark_png(encoded: bytes) -> bytes:
    """``encoded`` (a PNG file's bytes) with cablekit's text chunk after its header chunk."""
    if encoded[:8] != b"\x89PNG\r\n\x1a\n" or len(encoded) < 33:
        return encoded
    ihdr_end = 8 + 12 + struct.unpack(">I", encoded[8:12])[0]
    text = _png_chunk(b"tEXt", PNG_OWNER_KEYWORD + b"\x00" + PNG_OWNER_TEXT)
    return encoded[:ihdr_end] + text + encoded[ihdr_end:]


def is_cablekit_png(path: Path) -> bool:
    """Whether the file at ``path`` is a PNG carrying cablekit's text chunk."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(256)
    except OSError:
        return False
    return head[:8] == b"\x89PNG\r\n\x1a\n" and (
        b"tEXt" + PNG_OWNER_KEYWORD + b"\x00" + PNG_OWNER_TEXT in head
    )


# --- result files (Rerun recordings) ------------------------------------------------------

#: The start of every Rerun recording file.
RRD_MAGIC = b"RRF2"
#: The application id cablekit gives its recordings, as its recordings' store info
#: encodes it (protobuf field 1, 8 bytes), uncompressed near the start of the file.
RRD_OWNER_MARK = b"\x0a\x08cablekit"


def is_cablekit_recording(path: Path) -> bool:
    """Whether the file at ``path`` is a Rerun recording of the application ``cablekit``."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(1024)
    except OSError:
        return False
    return head.startswith(RRD_MAGIC) and RRD_OWNER_MARK in head

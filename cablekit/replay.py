"""Replay a sequence folder or a bag into online segmentation, as ``cablekit replay`` does.

The frames go through :func:`cablekit.interactive.replay.replay_sequence` (at
their recorded times with ``realtime``, else as fast as possible in the online
order) inside :func:`cablekit.segment.segment_folder`, so the options, the
prior, the fallback and the result folder are those of ``cablekit segment
--online``, and the masks equal its masks. The result folder's ``result.json``
gains a ``replay`` block (frames behind per action, the latency after the
target image).

Recorded times: the ``stamps_ns`` of the sequence's ``import_report.json`` (a
sequence ``import-bag`` wrote, or a bag replayed), else ``frame_rate`` frames
per second. A bag is imported with :func:`cablekit.io.bags_import.import_bag`
into a temporary folder beside the result folder, marked as cablekit's
(:func:`cablekit.io.images.temporary_folder`: one a killed run leaves is removed
by the next run onto the same result) and removed when the replay is written:
a sequence of 1280x720 colour and depth images is gigabytes in memory, on disk
a few hundred megabytes.
"""

from __future__ import annotations

import contextlib
import itertools
import shutil
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from cablekit.errors import FormatError, InputError
from cablekit.interactive.replay import DEFAULT_FRAME_RATE, ReplayConfig

if TYPE_CHECKING:
    from cablekit.interactive.replay import Clock, ReplayReport
    from cablekit.io.bags_read import ImportConfig
    from cablekit.segment import FolderSegmentation, SegmentOptions

#: What a replay's input is: a CMCor sequence folder or a bag.
SOURCE_KINDS = ("sequence", "bag")
#: Storage files of a rosbag2 folder, and bag files.
_BAG_SUFFIXES = (".mcap", ".db3", ".bag")


@dataclass(frozen=True)
class ReplayOptions:
    """How ``cablekit replay`` delivers the frames (beside :class:`~cablekit.segment.SegmentOptions`).

    Parameters
    ----------
    realtime : bool
        Each frame at its recorded time; else as fast as possible.
    speed : float
        Recorded time is divided by this (``--speed``).
    frame_rate : float
        Frames per second of a sequence without recorded stamps.
    clock : Clock, optional
        The time source (default the real clock).
    """

    realtime: bool = False
    speed: float = 1.0
    frame_rate: float = DEFAULT_FRAME_RATE
    clock: Clock | None = None

    def __post_init__(self) -> None:
        ReplayConfig(frame_rate=self.frame_rate, speed=self.speed)  # its checks, now


@dataclass
class FolderReplay:
    """What :func:`replay_folder` found.

    Attributes
    ----------
    segmentation : FolderSegmentation
        As :func:`~cablekit.segment.segment_folder` returns it (online).
    report : ReplayReport
    times : str
        Where the recorded times came from.
    """

    segmentation: FolderSegmentation
    report: ReplayReport
    times: str


def source_kind(path: Path) -> str:
    """``"bag"`` for a bag file or a rosbag2 folder, else ``"sequence"``.

    Raises
    ------
    InputError
        When ``path`` does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: does not exist (expected a sequence folder or a bag)")
    if path.is_file():
        return "bag"
    if (path / "metadata.yaml").is_file() or any(p.suffix in _BAG_SUFFIXES for p in path.iterdir()):
        return "bag"
    return "sequence"


def recorded_times(sequence_dir: Path) -> tuple[float, ...] | None:
    """Each image's recorded time, s since the first, from ``import_report.json``.

    Returns None when the sequence has no import report.

    Raises
    ------
    FormatError
        When the report is not JSON or its ``stamps_ns`` are not increasing integers.
    """
    from cablekit.io.bags_read import IMPORT_REPORT_FILE
    from cablekit.io.jsonio import read_json

    path = Path(sequence_dir) / IMPORT_REPORT_FILE
    if not path.is_file():
        return None
    doc = read_json(path)
    stamps = doc.get("stamps_ns") if isinstance(doc, dict) else None
    if not isinstance(stamps, list) or not stamps or not all(type(t) is int for t in stamps):
        raise FormatError(f"{path}: expected stamps_ns, a list of integer nanoseconds")
    if any(b < a for a, b in itertools.pairwise(stamps)):
        raise FormatError(f"{path}: stamps_ns go back in time")
    return tuple((t - stamps[0]) / 1e9 for t in stamps)


def _usable_times(sequence_dir: Path, images: int, rate: float, warn) -> tuple[float, ...] | None:
    """:func:`recorded_times` when they fit the ``images``; else None, with a warning."""
    try:
        times = recorded_times(sequence_dir)
    except FormatError as exc:
        warn(f"{exc}; replaying at {rate:g} frames/s")
        return None
    if times is not None and len(times) != images:
        warn(f"{sequence_dir}: import_report.json has {len(times)} stamps for {images} "
             f"images; replaying at {rate:g} frames/s")  # fmt: skip
        return None
    return times


@contextlib.contextmanager
def replay_input(
    source: Path,
    beside: Path,
    import_config: ImportConfig | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> Iterator[Path]:
    """The sequence folder to replay: ``source`` itself, or the bag imported.

    Parameters
    ----------
    source : Path
        A sequence folder or a bag (:func:`source_kind`).
    beside : Path
        The imported sequence goes into a marked temporary folder beside this path
        (the result folder), removed when the block ends.
    import_config : ImportConfig, optional
        How to read the bag (``cablekit import-bag``'s options); default: what
        ``export-bag`` recorded in it.
    progress : callable, optional
        ``progress(stage, done, total)`` of the import.
    """
    source = Path(source)
    if source_kind(source) == "sequence":
        yield source
        return
    from cablekit.io.bags_import import import_bag
    from cablekit.io.bags_info import ImportRequest, resolve_import
    from cablekit.io.images import temporary_folder

    config = import_config or resolve_import(source, ImportRequest(), threads=2)
    tmp = temporary_folder(Path(beside))
    try:
        sequence_dir = tmp / (source.stem if source.is_file() else source.name)
        import_bag(source, sequence_dir, config, progress)
        yield sequence_dir
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def replay_folder(
    sequence_dir: Path,
    options: SegmentOptions,
    replay: ReplayOptions | None = None,
    progress: Callable[[int, int], None] | None = None,
    warn: Callable[[str], None] | None = None,
) -> FolderReplay:
    """Replay the sequence in ``sequence_dir`` as ``cablekit replay`` does.

    Parameters
    ----------
    sequence_dir : Path
        A CMCor sequence folder (a bag: through :func:`replay_input`).
    options : SegmentOptions
        As ``cablekit segment``'s (``online`` is implied).
    replay : ReplayOptions, optional
    progress, warn : callable, optional
        As for :func:`~cablekit.segment.segment_folder`.

    Returns
    -------
    FolderReplay

    Raises
    ------
    CablekitError
        What :func:`~cablekit.segment.segment_folder` raises; the oracle flow.
    """
    from cablekit.interactive.replay import replay_sequence
    from cablekit.segment import segment_folder

    replay = replay or ReplayOptions()
    options = replace(options, online=True)
    warn = warn or (lambda line: warnings.warn(line, stacklevel=3))
    reports: list[tuple[ReplayReport, str]] = []

    def pipeline(sequence, flow, cfg, metric, frames_done):
        times = _usable_times(Path(sequence_dir), len(sequence), replay.frame_rate, warn)
        config = _replay_config(replay, times, threaded=not options.sequential)
        report = replay_sequence(sequence, flow, cfg, metric, config, frames_done)
        source = "recorded stamps" if times is not None else f"{replay.frame_rate:g} frames/s"
        reports.append((report, source))
        return report.result

    run = segment_folder(sequence_dir, options, progress, warn, pipeline=pipeline)
    if not reports:
        raise FormatError(f"{sequence_dir}: no frames were replayed")
    return FolderReplay(run, *reports[0])


def _replay_config(replay: ReplayOptions, times, threaded: bool) -> ReplayConfig:
    """The :class:`ReplayConfig` of the options and a sequence's recorded times."""
    clock = {"clock": replay.clock} if replay.clock is not None else {}
    return ReplayConfig(
        realtime=replay.realtime,
        times_s=times,
        frame_rate=replay.frame_rate,
        speed=replay.speed,
        threaded=threaded,
        **clock,
    )


def write_folder_replay(out: Path, replay: FolderReplay, source: Path) -> Path:
    """Write the result folder of ``replay`` (that of ``segment``, with a ``replay`` block).

    ``source`` (the sequence folder or bag given) is recorded as the input, in
    ``replay.input`` and ``extra.sequence_dir``.
    """
    from cablekit.segment import write_folder_segmentation

    block = {
        "input": str(source),
        "kind": source_kind(source),
        "times": replay.times,
        **replay.report.to_dict(),
    }
    run = replace(replay.segmentation, sequence_dir=Path(source))
    return write_folder_segmentation(out, run, sections={"replay": block})

"""Command-line pieces shared by several sub-commands (not a sub-command itself)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from cablekit.errors import CablekitError, InputError
from cablekit.flow.names import DIS_PRESET_NAMES, FLOW_METHODS

if TYPE_CHECKING:
    from cablekit.flow import FlowEstimator
    from cablekit.sequence import Sequence

#: The estimator options each ``--flow`` method accepts from the command line.
FLOW_OPTIONS = {
    "dis": ("preset", "finest_scale", "upscale", "patch_stride", "threads"),
    "farneback": ("threads",),
    "tvl1": ("threads",),
    "deepflow": ("threads",),
    "rlof": ("threads",),
    "raft": ("weights", "device"),
    "oracle": (),
}


T = TypeVar("T")

#: How :func:`parse_list` names the values of a cast in its error message.
_LIST_KINDS = {int: "integers", float: "numbers"}


def parse_list(text: str, name: str, cast: Callable[[str], T] = int) -> list[T]:
    """The values of a comma-separated option such as ``--views 2,5,15`` (blanks skipped).

    Parameters
    ----------
    text : str
        The option's value.
    name : str
        The option without its dashes, for the messages.
    cast : callable
        Turns one stripped item into a value; raises ``ValueError`` when it cannot.

    Raises
    ------
    InputError
        When an item cannot be cast, or when there is no item at all.
    """
    try:
        values = [cast(item.strip()) for item in text.split(",") if item.strip()]
    except ValueError:
        kind = _LIST_KINDS.get(cast, "values")
        raise InputError(f"--{name}: expected comma-separated {kind}, got {text!r}") from None
    if not values:
        raise InputError(f"--{name}: expected at least one value, got {text!r}")
    return values


def photometric_max_value(text: str) -> float | None:
    """``--photometric-max V|off``: a finite non-negative number, or None for ``off``."""
    if text.strip().lower() == "off":
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"expected a non-negative number or 'off', got {text!r}")
    return value


def _finest_scale(text: str) -> int | str:
    if text == "preset":
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a pyramid level or 'preset', got {text!r}"
        ) from None


def add_flow_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--flow`` and the estimator options to a sub-command's parser."""
    p.add_argument(
        "--flow",
        default="dis",
        choices=FLOW_METHODS,
        help="optical flow; oracle = the simulator's ground truth (default: dis)",
    )
    p.add_argument(
        "--no-crop", action="store_true", help="ignore the sequence's crop and scale factor"
    )
    p.add_argument(
        "--threads", type=int, metavar="N", help="OpenCV threads of the flow (default: OpenCV's)"
    )
    dis = p.add_argument_group("dis options")
    dis.add_argument(
        "--preset",
        choices=("auto", *DIS_PRESET_NAMES),
        help="DIS preset; auto: fast for flow inputs up to 0.25 MP (the board crop of a 640x360 "
        "image), ultrafast above, chosen on validation (default: auto)",
    )
    dis.add_argument(
        "--finest-scale",
        type=_finest_scale,
        metavar="N|preset",
        help="DIS finest pyramid level, or 'preset' for the preset's own (default: 0)",
    )
    dis.add_argument(
        "--upscale", type=float, metavar="F", help="resize images by F first (default: 1)"
    )
    dis.add_argument(
        "--patch-stride", type=int, metavar="PX", help="DIS patch stride (default: the preset's, 4)"
    )
    raft = p.add_argument_group("raft options (offline or GPU use)")
    raft.add_argument("--weights", type=Path, metavar="PATH", help="RAFT state-dict file")
    raft.add_argument("--device", metavar="DEVICE", help="torch device for RAFT (default: cpu)")


def flow_options(args: argparse.Namespace) -> dict[str, Any]:
    """Keyword options of :func:`cablekit.flow.make_flow_estimator` from the command line."""
    allowed = FLOW_OPTIONS[args.flow]
    options: dict[str, Any] = {}
    for key in (
        "preset",
        "finest_scale",
        "upscale",
        "patch_stride",
        "threads",
        "weights",
        "device",
    ):
        value = getattr(args, key)
        if value is None:
            continue
        if key not in allowed:
            raise InputError(f"--{key.replace('_', '-')}: does not apply to --flow {args.flow}")
        options[key] = None if value == "preset" else value
    return options


def with_option_names(exc: CablekitError, names: dict[str, str]) -> CablekitError:
    """``exc`` with a leading internal field name (``tau_s: ...``) replaced by its option.

    Parameters
    ----------
    exc : CablekitError
    names : dict
        Internal name -> command-line option, e.g. ``{"tau_s": "--tau-s"}``.
    """
    text = str(exc)
    field, sep, rest = text.partition(":")
    if sep and field in names:
        return type(exc)(f"{names[field]}:{rest}")
    return exc


def flow_estimator_from_args(
    args: argparse.Namespace, sequence: Sequence, sequence_dir: Path
) -> FlowEstimator:
    """The ``--flow`` estimator for a sequence, on its crop unless ``--no-crop``."""
    from cablekit.flow import sequence_flow_estimator

    crop = None if args.no_crop else sequence.metadata.crop
    return sequence_flow_estimator(args.flow, sequence_dir, crop, **flow_options(args))


def add_executor_arguments(p: argparse.ArgumentParser) -> None:
    """``--jobs N`` (local processes) and ``--ray [ADDRESS]`` for a dataset-scale command."""
    p.add_argument(
        "--jobs", type=int, default=1, metavar="N", help="local parallel processes (default: 1)"
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run on a Ray cluster at ADDRESS (host:port or auto; alone: a local Ray "
        "instance); needs pip install 'cablekit[ray]' and --out on a path every node sees",
    )


def executor_from_args(args: argparse.Namespace):
    """The :class:`~cablekit.executor.ExecutorConfig` of :func:`add_executor_arguments`."""
    from cablekit.executor import ExecutorConfig

    return ExecutorConfig(jobs=args.jobs, ray=args.ray)

"""What an exploration records, and its JSON (MCor paper, Sec. V-B; Table VII data).

Per explored cable, one :class:`CableExploration` with its executed grasps
(:class:`GraspRecord`, one CMCor sequence each) and every proposal of
Algorithm 1 with what became of it (:class:`ProposalRecord`). It is written
last, as ``exploration/<cable>.json`` beside the dataset, so a run resumes
cable by cable (:func:`load_exploration`); :class:`CablePaths` names the files
of a cable and :func:`remove_cable_outputs` deletes what an earlier run wrote
for it.
"""

from __future__ import annotations

import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path

from cablekit.errors import FormatError, InputError
from cablekit.explore.names import EXPLORATION_DIR, EXPLORATION_KIND, EXPLORE_SPLIT
from cablekit.io import ANNOTATIONS_DIR, BUFFERS_DIR, atomic_path
from cablekit.io.cmcor import SEQUENCE_KIND
from cablekit.io.outputs import (
    check_removable,
    read_owner,
    remove_cablekit_pngs,
    remove_result,
)


@dataclass
class GraspRecord:
    """One executed grasp (one CMCor sequence).

    Attributes
    ----------
    sequence : str
        Sequence name.
    source : str
        ``"initial"`` (the drawn segment) or ``"proposal"``.
    cable, vertex : int
        Ground truth: the cable and vertex the fingers closed on.
    position : list of 3 floats
        TCP at the grasp, robot base frame, metres.
    aim : list of 3 floats
        The segment pose centre the robot aimed at (its "previous grasp" point).
    pixel : list of 2 floats
        ``(u, v)`` of ``aim`` in the image.
    """

    sequence: str
    source: str
    cable: int
    vertex: int
    position: list[float]
    aim: list[float]
    pixel: list[float]


@dataclass
class ProposalRecord:
    """One grasp proposal of Algorithm 1 and what became of it (Table VII).

    Attributes
    ----------
    step : int
        Number of grasps executed before it was proposed.
    pixel : list of 2 ints
        ``(u, v)`` of the sampled pixel.
    bbox : list of 4 ints
        ``(x, y, w, h)`` of the segment.
    vote_level : int
    center, axis : list of 3 floats
        Its pose (robot base frame).
    reachable : bool
    reason : str
        Why it is not reachable ("reachable" otherwise).
    category : str
        :class:`~cablekit.grasp.ProposalCategory` value from ground truth.
    executed : bool
    mask_file : str
        The segment mask (cropped to ``bbox``), relative to the cable's folder.
    check : str
        The checked sampler's outcome, ``"kept"``, ``"kept: other instance"`` or ``"moved:
        <reason>"`` (:data:`~cablekit.explore.proposals.CHECK_OUTCOMES`); ``""`` with the
        paper's sampler.
    moved_from : list of 2 ints or None
        ``(u, v)`` of Algorithm 1's pixel when the proposal was moved.
    """

    step: int
    pixel: list[int]
    bbox: list[int]
    vote_level: int
    center: list[float]
    axis: list[float]
    reachable: bool
    reason: str
    category: str
    executed: bool
    mask_file: str
    check: str = ""
    moved_from: list[int] | None = None


@dataclass
class CableExploration:
    """Everything recorded while exploring one cable.

    Attributes
    ----------
    name : str
        Group name (sequences are ``<name>_g<k>``).
    index : int
        Cable number in the run.
    kind : str
        ``"hose"`` or ``"rope"``.
    target_cable : int
        Instance id of the explored cable in its scene.
    scene : dict
        Background, mount, number of cables.
    grasps : list of GraspRecord
    proposals : list of ProposalRecord
    dropped : list of dict
        Proposals the checked sampler dropped: ``step``, ``pixel`` ``(u, v)``, ``outcome``
        (``"dropped: <reason>"``); never tried by the robot, not in ``proposals``.
    stop_reason : str
        Why exploration ended.
    config : dict
        :meth:`ExploreConfig.fingerprint`.
    """

    name: str
    index: int
    kind: str
    target_cable: int
    scene: dict
    grasps: list[GraspRecord] = field(default_factory=list)
    proposals: list[ProposalRecord] = field(default_factory=list)
    dropped: list[dict] = field(default_factory=list)
    stop_reason: str = ""
    config: dict = field(default_factory=dict)

    @property
    def sequences(self) -> list[str]:
        return [g.sequence for g in self.grasps]

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> CableExploration:
        d = dict(data)
        d.pop("true_endpoints", None)  # written by earlier versions, recomputed by the report
        d["grasps"] = [GraspRecord(**g) for g in d.get("grasps", [])]
        d["proposals"] = [ProposalRecord(**p) for p in d.get("proposals", [])]
        return cls(**d)


def action_mask_file(sequence: str, action: int) -> str:
    """File name of one action's MCor mask inside a cable's exploration folder."""
    return f"{sequence}_mcor_action{action}.png"


@dataclass
class CablePaths:
    """Where one explored cable's files go below the dataset root ``root``."""

    root: Path
    name: str

    @property
    def buffers(self) -> Path:
        return self.root / BUFFERS_DIR

    @property
    def folder(self) -> Path:
        return self.root / EXPLORATION_DIR / self.name

    @property
    def record(self) -> Path:
        return self.root / EXPLORATION_DIR / f"{self.name}.json"


def remove_cable_outputs(paths: CablePaths) -> None:
    """Delete what an earlier run wrote for a cable (its record, masks, sequences, annotations).

    Only inside a folder claimed as an exploration output
    (:func:`cablekit.io.outputs.claim_output_folder`); anything else is refused. Of the
    cable's folders only what cablekit wrote goes: its grasps' CMCor sequences whole
    (a sequence holding other files is refused), and cablekit's PNGs in its mask and
    annotation folders (other files stay).
    """
    owner = read_owner(paths.root)
    if owner is None or owner["kind"] != EXPLORATION_KIND:
        raise InputError(
            f"{paths.root}: not a cablekit exploration output; refusing to delete in it"
        )
    sequences = _grasp_folders(paths.buffers, paths.name)
    for d in sequences:  # refuse before anything is deleted
        check_removable(d, SEQUENCE_KIND)
    for d in sequences:
        remove_result(d, SEQUENCE_KIND)
    for d in _grasp_folders(paths.root / ANNOTATIONS_DIR / EXPLORE_SPLIT, paths.name):
        remove_cablekit_pngs(d)
    remove_cablekit_pngs(paths.folder)
    paths.record.unlink(missing_ok=True)


def _grasp_folders(folder: Path, name: str) -> list[Path]:
    """The folders ``<name>_gN`` (one per grasp) in ``folder``, sorted."""
    if not folder.is_dir():
        return []
    pattern = re.compile(rf"{re.escape(name)}_g\d+")
    return sorted(d for d in folder.glob(f"{name}_g[0-9]*") if pattern.fullmatch(d.name))


def load_cable_record(path: Path) -> CableExploration:
    """Read one ``exploration/<name>.json``."""
    try:
        return CableExploration.from_dict(json.loads(Path(path).read_text()))
    except (OSError, json.JSONDecodeError, TypeError, KeyError) as exc:
        raise FormatError(f"{path}: not an exploration record ({exc})") from None


def write_cable_record(path: Path, record: CableExploration) -> None:
    """Write one ``exploration/<name>.json`` (under a temporary name, then renamed)."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(record.to_dict(), indent=1))


def load_exploration(root: Path) -> list[CableExploration]:
    """The cable records of a finished (or partial) exploration folder, in cable order."""
    folder = Path(root) / EXPLORATION_DIR
    if not folder.is_dir():
        raise FormatError(f"{root}: no {EXPLORATION_DIR}/ folder (not an exploration output)")
    return [load_cable_record(p) for p in sorted(folder.glob("cable*.json"))]

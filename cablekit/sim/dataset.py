"""A simulated CMCor dataset: a scenario mix like Table I of the MCor paper.

``8`` cable configurations over the ``4`` backgrounds (plain wood, bushes,
printed cables, printed hoses), mostly hoses on task boards and some ropes on
frames, ``2-6`` cables each and a share of tightly entangled hard cases.
Sequences are spread round-robin over the configurations (the first
``validation`` ones form the validation split, one per configuration), each
grasps one cable of its configuration at a random free vertex; sequences on
the same cable form a multi-grasp group. Everything is deterministic from the
seed, and each sequence is an independent :class:`SequenceJob`, so they can
run through :mod:`cablekit.executor` (local processes or Ray) and a run can
be resumed (finished sequences are skipped, half-written ones redone, see
:func:`pending_jobs`). The settings are recorded in ``<root>/simulation.json``
and a rerun with other settings is refused (:func:`check_dataset_settings`),
so a dataset never mixes, say, 320x180 and 160x90 sequences.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from cablekit.errors import CablekitError, FormatError, InputError
from cablekit.executor import ExecutorConfig, run_tasks
from cablekit.io import (
    BUFFERS_DIR,
    MULTIGRASP_FILE,
    annotation_dir,
    is_complete_sequence,
    read_json,
    write_json,
    write_multigrasp,
)
from cablekit.io.images import remove_abandoned_temporaries
from cablekit.sim.camera_effects import CameraEffects, render_settings
from cablekit.sim.interaction import InteractionConfig, make_grasp, record_interaction
from cablekit.sim.scene import SceneConfig, build_scene
from cablekit.sim.scene_layout import PlacementError, cables_placeable
from cablekit.sim.textures import BACKGROUNDS
from cablekit.sim.writer import GroundTruthConfig, write_recording

#: The settings of a simulated dataset, in its root (written by :func:`record_dataset_settings`).
SETTINGS_FILE = "simulation.json"
SETTINGS_KIND = "cablekit simulated dataset"


@dataclass(frozen=True)
class DatasetConfig:
    """What a simulated dataset contains.

    Parameters
    ----------
    validation, test : int
        Sequences per split (Table I: 8 and 66).
    seed : int
        Everything is drawn from it.
    configurations : int
        Cable configurations (Table I: 8).
    rope_configurations : int
        How many of them are ropes on a frame (Table I: 6 of 27 cables are ropes).
    entangled_configurations : int
        How many are tightly entangled hard cases.
    scene : SceneConfig
        Image size and physics; background, mount, cable count and
        entanglement are set per configuration.
    interaction : InteractionConfig
    ground_truth : GroundTruthConfig
    camera : CameraEffects or None
        What a real camera adds (None: the clean renders); each sequence's
        noise and drift get their own seed.
    """

    validation: int = 8
    test: int = 66
    seed: int = 0
    configurations: int = 8
    rope_configurations: int = 2
    entangled_configurations: int = 2
    scene: SceneConfig = field(default_factory=SceneConfig)
    interaction: InteractionConfig = field(default_factory=InteractionConfig)
    ground_truth: GroundTruthConfig = field(default_factory=GroundTruthConfig)
    camera: CameraEffects | None = None

    def __post_init__(self) -> None:
        if self.validation < 0 or self.test < 0 or self.validation + self.test == 0:
            raise InputError(
                f"dataset: expected non-negative split sizes, not both 0, got "
                f"{self.validation} and {self.test}"
            )
        if self.configurations < 1:
            raise InputError(f"configurations: expected >= 1, got {self.configurations}")
        if not 0 <= self.rope_configurations <= self.configurations:
            raise InputError("rope_configurations: expected 0..configurations")
        if not 0 <= self.entangled_configurations <= self.configurations:
            raise InputError("entangled_configurations: expected 0..configurations")


@dataclass(frozen=True)
class SequenceJob:
    """Everything needed to simulate and write one sequence (picklable).

    Parameters
    ----------
    name : str
        Sequence folder name.
    split : str
        ``validation`` or ``test``.
    configuration : int
        Index of the cable configuration.
    scene : SceneConfig
    scene_seed : int
        Seed of the configuration's scene (shared by its sequences).
    cable, vertex : int
        The grasp.
    interaction : InteractionConfig
    ground_truth : GroundTruthConfig
    camera : CameraEffects or None
    """

    name: str
    split: str
    configuration: int
    scene: SceneConfig
    scene_seed: int
    cable: int
    vertex: int
    interaction: InteractionConfig
    ground_truth: GroundTruthConfig
    camera: CameraEffects | None = None


def configuration_scenes(config: DatasetConfig) -> list[tuple[SceneConfig, int]]:
    """The cable configurations: ``(scene config, scene seed)`` each.

    Backgrounds cycle through Table I's four; ropes and entangled cases are
    placed at seeded random configurations; 2-6 cables each.
    """
    rng = np.random.default_rng([config.seed, 0])
    n = config.configurations
    ropes = set(rng.choice(n, config.rope_configurations, replace=False).tolist())
    entangled = set(rng.choice(n, config.entangled_configurations, replace=False).tolist())
    out = []
    for k in range(n):
        count = int(rng.integers(4, 7)) if k in entangled else int(rng.integers(2, 6))
        scene = replace(
            config.scene,
            background=BACKGROUNDS[k % len(BACKGROUNDS)],
            mount="frame" if k in ropes else "board",
            cable_count=count,
            entangled=k in entangled,
        )
        out.append((scene, placeable_seed(scene, rng)))
    return out


#: Scene seeds drawn for one configuration before a dataset gives up.
MAX_SCENE_DRAWS = 20


def placeable_seed(scene: SceneConfig, rng: np.random.Generator) -> int:
    """A scene seed from ``rng`` whose cables can be placed without overlap; where the first
    draw cannot (a crowded, entangled configuration), the next ones are tried, so a dataset
    seed never fails for one unlucky scene.

    Raises
    ------
    PlacementError
        No placeable seed in :data:`MAX_SCENE_DRAWS` draws.
    """
    for _ in range(MAX_SCENE_DRAWS):
        seed = int(rng.integers(2**31))
        if cables_placeable(scene, seed):
            return seed
    raise PlacementError(
        f"scene: could not place {scene.cable_count} cables without overlap in "
        f"{MAX_SCENE_DRAWS} scene draws; try another seed"
    )


def dataset_jobs(config: DatasetConfig) -> list[SequenceJob]:
    """All sequences of the dataset, in a fixed order (validation first)."""
    scenes = configuration_scenes(config)
    rng = np.random.default_rng([config.seed, 1])
    total = config.validation + config.test
    jobs = []
    visits = [0] * len(scenes)
    for i in range(total):
        k = i % len(scenes)
        scene, seed = scenes[k]
        cable = (visits[k] + int(seed % 7)) % scene.cable_count
        visits[k] += 1
        n = scene.segments
        vertex = int(rng.integers(round(0.2 * n), round(0.8 * n) + 1))
        split = "validation" if i < config.validation else "test"
        jobs.append(
            SequenceJob(
                name=f"sim_c{k}_{i:03d}",
                split=split,
                configuration=k,
                scene=scene,
                scene_seed=seed,
                cable=cable,
                vertex=vertex,
                interaction=config.interaction,
                ground_truth=config.ground_truth,
                camera=_sequence_camera(config, i),
            )
        )
    return jobs


def _sequence_camera(config: DatasetConfig, i: int) -> CameraEffects | None:
    """Sequence ``i``'s camera effects: the dataset's, with a seed of its own."""
    if config.camera is None:
        return None
    seed = int(np.random.default_rng([config.seed, 2, i]).integers(2**31))
    return replace(config.camera, seed=seed)


def multigrasp_groups(jobs: list[SequenceJob]) -> list[list[str]]:
    """Sequences recorded on the same cable of the same configuration, by first appearance."""
    groups: dict[tuple[int, int], list[str]] = {}
    for job in jobs:
        groups.setdefault((job.configuration, job.cable), []).append(job.name)
    return [names for names in groups.values() if len(names) > 1]


def sequence_path(root: Path, job: SequenceJob) -> Path:
    return Path(root) / BUFFERS_DIR / job.name


def is_job_done(root: Path, job: SequenceJob) -> bool:
    """Whether the sequence folder is complete and its annotation exists."""
    path = sequence_path(root, job)
    if not is_complete_sequence(path):
        return False
    folder = annotation_dir(root, job.split, job.name)
    return folder.is_dir() and any(folder.glob("cable_mask_*.png"))


def pending_jobs(root: Path, jobs: list[SequenceJob]) -> list[SequenceJob]:
    """Jobs still to run; removes left-overs of interrupted runs (hidden temporary folders).

    Left-overs are removed only in a dataset cablekit started (its :data:`SETTINGS_FILE`
    is there), and only those that carry the mark of a cablekit process that has ended
    (:func:`~cablekit.io.images.remove_abandoned_temporaries`): an unmarked
    ``.<sequence>.*.tmp``, or one a running process still fills, is left alone.
    """
    pending = [j for j in jobs if not is_job_done(root, j)]
    if _started_by_cablekit(root):
        remove_abandoned_sequences(root, jobs)
    return pending


def _started_by_cablekit(root: Path) -> bool:
    """Whether ``root`` holds the dataset settings file cablekit writes."""
    path = Path(root) / SETTINGS_FILE
    if not path.is_file():
        return False
    try:
        read_settings_record(path)
    except CablekitError:
        return False
    return True


def read_settings_record(path: Path) -> dict:
    """The contents of a :data:`SETTINGS_FILE`.

    Raises
    ------
    FormatError
        The file is unreadable or not one cablekit wrote.
    """
    data = read_json(path)
    if not isinstance(data, dict) or data.get("kind") != SETTINGS_KIND:
        raise FormatError(f"{path}: not a cablekit dataset settings file")
    return data


def run_job(root: Path, job: SequenceJob) -> str:
    """Simulate and write one sequence with its annotation; returns its name.

    Runs in a worker process: builds the configuration's scene from its seed,
    settles it, grasps, records the interaction and writes the sequence.
    """
    scene = build_scene(
        job.scene, np.random.default_rng(job.scene_seed), render_settings(job.camera)
    )
    try:
        scene.settle()
        grasp = make_grasp(scene, job.cable, job.vertex, job.interaction.actions)
        recording = record_interaction(scene, grasp, job.interaction)
        write_recording(
            sequence_path(root, job),
            scene,
            recording,
            job.ground_truth,
            annotation=(Path(root), job.split),
            effects=job.camera,
        )
    finally:
        scene.close()
    return job.name


def write_dataset_index(root: Path, jobs: list[SequenceJob]) -> None:
    """Write ``multigrasp_sequences.json`` for the dataset's jobs."""
    write_multigrasp(Path(root) / MULTIGRASP_FILE, multigrasp_groups(jobs))


# --- settings of a dataset on disk ----------------------------------------------------------


def dataset_settings(config: DatasetConfig) -> dict:
    """The JSON form of ``config`` as :data:`SETTINGS_FILE` records it."""
    return json.loads(json.dumps(asdict(config)))


def _differences(old: object, new: object, prefix: str = "") -> list[str]:
    """``"key: old -> new"`` for every leaf where two settings trees differ."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new), key=str):
            out += _differences(old.get(key), new.get(key), f"{prefix}{key}.")
        return out
    return [] if old == new else [f"{prefix[:-1]} {old} -> {new}"]


def check_dataset_settings(root: Path, config: DatasetConfig) -> None:
    """Refuse to add to a dataset simulated with other settings.

    A folder without :data:`SETTINGS_FILE` must hold no sequences yet.

    Raises
    ------
    InputError
        Naming the folder and the first differing settings.
    FormatError
        When :data:`SETTINGS_FILE` is not one cablekit wrote.
    """
    root = Path(root)
    path = root / SETTINGS_FILE
    if not path.is_file():
        buffers = root / BUFFERS_DIR
        if buffers.is_dir() and any(is_complete_sequence(p) for p in buffers.iterdir()):
            raise InputError(
                f"--out {root}: holds sequences but no {SETTINGS_FILE}, so its settings are "
                "unknown; simulate into a new folder"
            )
        return
    data = read_settings_record(path)
    diff = _differences(data.get("settings"), dataset_settings(config))
    if diff:
        shown = "; ".join(diff[:3]) + ("; ..." if len(diff) > 3 else "")
        raise InputError(
            f"--out {root}: the dataset there was simulated with other settings ({shown}); "
            "rerun with the same options or use another folder"
        )


def record_dataset_settings(root: Path, config: DatasetConfig) -> None:
    """Write :data:`SETTINGS_FILE` (atomically) unless it is there."""
    path = Path(root) / SETTINGS_FILE
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        write_json(
            path, {"kind": SETTINGS_KIND, "version": 1, "settings": dataset_settings(config)}
        )


# --- running --------------------------------------------------------------------------------


@dataclass(frozen=True)
class DatasetTask:
    """One sequence to simulate into a dataset root: the executor's task (picklable)."""

    root: Path
    job: SequenceJob


def run_task(task: DatasetTask) -> str:
    """:func:`run_job` of a :class:`DatasetTask` (the executor's top-level function)."""
    return run_job(task.root, task.job)


def plan_dataset(root: Path, config: DatasetConfig) -> tuple[list[SequenceJob], list[SequenceJob]]:
    """Every sequence of the dataset in ``root``, and those still to simulate.

    Refuses other settings than recorded (:func:`check_dataset_settings`) and
    removes the left-overs of interrupted runs (:func:`pending_jobs`).
    """
    check_dataset_settings(root, config)
    jobs = dataset_jobs(config)
    return jobs, pending_jobs(root, jobs)


def simulate_dataset(
    root: Path,
    config: DatasetConfig,
    executor: ExecutorConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[SequenceJob]:
    """Simulate (or complete) a dataset in ``root``; returns all its sequences.

    Checks and records the settings, skips the finished sequences, redoes
    half-written ones, runs the rest through :func:`cablekit.executor.run_tasks`
    and writes the multi-grasp index.

    Parameters
    ----------
    root : Path
        The dataset root; with Ray, a path every worker sees.
    config : DatasetConfig
    executor : ExecutorConfig
        Local processes (default: in this process) or Ray.
    progress : callable or None
        Called with ``1`` per finished sequence.
    """
    root = Path(root)
    jobs, pending = plan_dataset(root, config)
    record_dataset_settings(root, config)
    try:
        run_tasks(run_task, [DatasetTask(root, job) for job in pending], executor, progress)
    except BaseException:  # Ctrl-C, SIGTERM, a failed task: the stopped workers' folders
        remove_abandoned_sequences(root, pending)
        raise
    write_dataset_index(root, jobs)
    return jobs


def remove_abandoned_sequences(root: Path, jobs: list[SequenceJob]) -> None:
    """Delete the temporary sequence folders of ``jobs`` whose worker has ended.

    Only folders marked as cablekit's by a process that is gone
    (:func:`~cablekit.io.images.remove_abandoned_temporaries`); run after the workers stopped.
    """
    for job in jobs:
        remove_abandoned_temporaries(sequence_path(root, job))

"""Mask training data: rendered photos of random cable scenes with exact cable masks.

Layout of a mask dataset folder::

    DIR/masks.json            kind, seed, count, size, the configs, per-image cable counts
    DIR/images/000000.png     RGB photo (8-bit, photo effects applied)
    DIR/masks/000000.png      cable mask, 255 = cable, 0 = not
    DIR/instances/000000.png  cable instance per pixel (8-bit): 0 = none, k = cable k

Image ``i`` depends only on ``(seed, i)``: images are drawn in chunks of
``chunk`` that share a texture bank seeded by ``(seed, chunk index)``, and
each image has its own generator seeded by ``(seed, i)``, so the result does
not depend on the number of processes. Chunks are the tasks of cablekit's
executor (:func:`cablekit.executor.run_tasks`: local processes or Ray); a
worker process rasterises in its own thread (``LP_NUM_THREADS=0`` for Mesa's
llvmpipe unless set), which costs less CPU than llvmpipe's thread pool when
the processes already fill the cores, and gives the same pixels.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from cablekit.errors import FormatError, InputError
from cablekit.io.images import output_folder, read_image_rgb, read_mask
from cablekit.io.jsonio import read_json, write_json
from cablekit.sim.masks.backgrounds import background_photos, background_sources, photo_texture
from cablekit.sim.masks.board import BoardSceneConfig, render_board_sample
from cablekit.sim.masks.composite import CompositeConfig, compose_harness
from cablekit.sim.masks.layout import LayoutConfig, TextureBank, random_layout
from cablekit.sim.masks.photo import PhotoConfig, photo_effects
from cablekit.sim.masks.renderer import MaskRenderer, MaskRenderSettings
from cablekit.sim.masks.textures import random_texture

#: The index file every mask dataset holds.
INDEX_FILE = "masks.json"
#: PNG settings of the written images: zlib level 1 with run-length matching and the
#: "up" row filter. On noisy rendered photos this encodes ~3x faster than OpenCV's
#: defaults (adaptive filters, level 3) for files ~2 % smaller; lossless either way.
#: (OpenCV < 4.10 has no filter choice and uses its default filters.)
PNG_PARAMS = [
    cv2.IMWRITE_PNG_COMPRESSION,
    1,
    cv2.IMWRITE_PNG_STRATEGY,
    cv2.IMWRITE_PNG_STRATEGY_RLE,
]
if hasattr(cv2, "IMWRITE_PNG_FILTER"):
    PNG_PARAMS += [cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]

#: ``kind`` written into the index file.
DATASET_KIND = "cablekit-mask-dataset"
#: What a mask dataset's images show: random cable scenes (:mod:`.layout`), or the
#: interaction simulator's task-board scenes (:mod:`.board`).
SCENE_KINDS = ("random", "board", "harness")


@dataclass(frozen=True)
class MaskDatasetConfig:
    """What :func:`write_mask_dataset` renders.

    Parameters
    ----------
    count : int
        Number of images.
    width, height : int
        Image size in pixels.
    seed : int
        Dataset seed.
    chunk : int
        Images sharing one texture bank (the unit of work of a process).
    scenes : str
        One of :data:`SCENE_KINDS`: ``"random"`` (``layout``), ``"board"`` (``board``) or
        ``"harness"`` (:mod:`cablekit.sim.masks.composite`, ``harness``).
    backgrounds : str or None
        A background folder (:mod:`cablekit.sim.masks.backgrounds`): random scenes then
        texture ``photo_share`` of their surfaces with crops of its photos.
    photo_share : float
        Share of the texture slots that are photos when ``backgrounds`` is set.
    """

    count: int = 1000
    width: int = 512
    height: int = 512
    seed: int = 0
    chunk: int = 16
    scenes: str = "random"
    backgrounds: str | None = None
    photo_share: float = 0.5
    layout: LayoutConfig = field(default_factory=LayoutConfig)
    photo: PhotoConfig = field(default_factory=PhotoConfig)
    render: MaskRenderSettings = field(default_factory=MaskRenderSettings)
    board: BoardSceneConfig = field(default_factory=BoardSceneConfig)
    harness: CompositeConfig = field(default_factory=CompositeConfig)

    def __post_init__(self) -> None:
        if self.scenes not in SCENE_KINDS:
            raise InputError(
                f"--scenes: expected one of {', '.join(SCENE_KINDS)}, got {self.scenes!r}"
            )
        if self.count < 1:
            raise InputError(f"--count: expected >= 1, got {self.count}")
        if self.width < 16 or self.height < 16:
            raise InputError(f"--width/--height: expected at least 16x16, got {self.width}x{self.height}")
        if self.chunk < 1:
            raise InputError(f"chunk: expected >= 1, got {self.chunk}")
        if not 0.0 <= self.photo.depth_of_field_probability <= 1.0:
            raise InputError(
                "--depth-of-field: expected a share in [0, 1], got "
                f"{self.photo.depth_of_field_probability}"
            )
        if not 0.0 <= self.photo_share <= 1.0:
            raise InputError(f"photo_share: expected a value in [0, 1], got {self.photo_share}")
        if self.backgrounds is not None:
            background_photos(Path(self.backgrounds))


@dataclass
class MaskSample:
    """One generated image: ``rgb`` (H, W, 3) uint8, ``instances`` (H, W) uint8."""

    rgb: np.ndarray
    instances: np.ndarray

    @property
    def mask(self) -> np.ndarray:
        """``(H, W)`` bool cable mask."""
        return self.instances > 0


def texture_bank(config: MaskDatasetConfig, chunk: int) -> TextureBank:
    """The texture slots of chunk ``chunk`` (seeded by ``(seed, 0, chunk)``; with
    ``config.backgrounds``, photo slots replace some, drawn from ``(seed, 2, chunk)``)."""
    rng = np.random.default_rng([config.seed, 0, chunk])
    size = config.render.texture_size
    slots = [
        ((config.seed, chunk, k), random_texture(rng, size))
        for k in range(config.render.texture_slots)
    ]
    if config.backgrounds is not None:
        photos = background_photos(Path(config.backgrounds))
        pick = np.random.default_rng([config.seed, 2, chunk])
        for k in range(len(slots)):
            if pick.random() < config.photo_share:
                slots[k] = ((config.seed, chunk, k, "photo"), photo_texture(pick, photos, size))
    return TextureBank(slots)


def render_sample(
    renderer: MaskRenderer, config: MaskDatasetConfig, bank: TextureBank, index: int
) -> MaskSample:
    """Image ``index`` of the dataset ``config`` describes (its generator: ``(seed, 1, index)``)."""
    rng = np.random.default_rng([config.seed, 1, index])
    layout = random_layout(rng, config.layout, config.width, config.height, bank)
    rgb, instances = renderer.render(layout)
    return MaskSample(photo_effects(rgb, rng, config.photo, instances > 0), instances)


def board_sample(config: MaskDatasetConfig, index: int) -> MaskSample:
    """Task-board image ``index`` (its generator: ``(seed, 1, index)``)."""
    rng = np.random.default_rng([config.seed, 1, index])
    return MaskSample(
        *render_board_sample(rng, config.board, config.photo, config.width, config.height)
    )


def harness_sample(config: MaskDatasetConfig, index: int) -> MaskSample:
    """Composed harness image ``index`` (its generator: ``(seed, 1, index)``)."""
    rng = np.random.default_rng([config.seed, 1, index])
    photos = None if config.backgrounds is None else background_photos(Path(config.backgrounds))
    return MaskSample(
        *compose_harness(rng, config.width, config.height, photos, config.harness, config.photo)
    )


#: The renderer this process reuses from chunk to chunk, by (width, height, settings).
_SHARED_RENDERER: dict[tuple, MaskRenderer] = {}


def shared_renderer(width: int, height: int, settings: MaskRenderSettings) -> MaskRenderer:
    """This process's renderer for ``width x height`` and ``settings``, created once.

    A GL context and the model's upload cost about 0.2 s of CPU, 15 ms per image of a
    16-image chunk; the renderer holds no state from one image to the next (every
    image writes its textures, geoms, lights and camera), so reusing it gives the
    same pixels. One is kept at a time; :func:`release_shared_renderer` closes it.
    """
    key = (int(width), int(height), settings)
    if key not in _SHARED_RENDERER:
        release_shared_renderer()
        _SHARED_RENDERER[key] = MaskRenderer(width, height, settings)
    return _SHARED_RENDERER[key]


def release_shared_renderer() -> None:
    """Close the renderer :func:`shared_renderer` keeps (if any)."""
    while _SHARED_RENDERER:
        _SHARED_RENDERER.popitem()[1].close()


def generate_chunk(config: MaskDatasetConfig, chunk: int) -> list[tuple[int, MaskSample]]:
    """Render every image of chunk ``chunk``; returns ``(index, sample)`` pairs."""
    first = chunk * config.chunk
    indices = range(first, min(first + config.chunk, config.count))
    if config.scenes == "board":
        return [(i, board_sample(config, i)) for i in indices]
    if config.scenes == "harness":
        return [(i, harness_sample(config, i)) for i in indices]
    bank = texture_bank(config, chunk)
    renderer = shared_renderer(config.width, config.height, config.render)
    return [(i, render_sample(renderer, config, bank, i)) for i in indices]


def _file_name(index: int) -> str:
    return f"{index:06d}.png"


def write_chunk(config: MaskDatasetConfig, chunk: int, folder: Path) -> list[int]:
    """Render chunk ``chunk`` into ``folder``; returns the cable count of each image."""
    counts = []
    for index, sample in generate_chunk(config, chunk):
        name = _file_name(index)
        _write_png(folder / "images" / name, cv2.cvtColor(sample.rgb, cv2.COLOR_RGB2BGR))
        _write_png(folder / "masks" / name, np.where(sample.mask, 255, 0).astype(np.uint8))
        _write_png(folder / "instances" / name, sample.instances)
        counts.append(int(sample.instances.max()))
    return counts


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of a mask dataset to render into ``folder`` (picklable, for the executor).

    ``worker`` marks a task run in a worker process (GL rasterises in one thread there).
    """

    config: MaskDatasetConfig
    chunk: int
    folder: Path
    worker: bool = False


def write_chunk_task(task: ChunkTask) -> list[int]:
    """:func:`write_chunk` of a :class:`ChunkTask` (the executor's top-level function)."""
    if task.worker:
        os.environ.setdefault("LP_NUM_THREADS", "0")
    return write_chunk(task.config, task.chunk, task.folder)


def _write_png(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image, PNG_PARAMS):
        raise InputError(f"{path}: could not write the image")


def _config_dict(config: MaskDatasetConfig) -> dict:
    return dataclasses.asdict(config)


def write_mask_dataset(
    out: Path,
    config: MaskDatasetConfig,
    jobs: int = 1,
    progress: Callable[[int], None] | None = None,
    ray: str | None = None,
) -> Path:
    """Render a mask dataset into the folder ``out`` (written under a temporary name).

    Parameters
    ----------
    out : Path
        Missing, empty, or an earlier mask dataset (replaced); anything else is refused.
    config : MaskDatasetConfig
    jobs : int
        Processes rendering chunks in parallel (the result does not depend on it).
    progress : callable, optional
        Called with the number of images done whenever a chunk finishes.
    ray : str or None
        Run the chunks on a Ray cluster at this address instead (``""``: a local
        instance; see :class:`cablekit.executor.ExecutorConfig`); ``out`` must be on a
        path every node sees.
    """
    from cablekit.executor import ExecutorConfig, run_tasks

    executor = ExecutorConfig(jobs=jobs, ray=ray)
    chunks = range((config.count + config.chunk - 1) // config.chunk)
    worker = jobs > 1 or ray is not None
    with output_folder(Path(out), "mask dataset") as tmp:
        for sub in ("images", "masks", "instances"):
            (tmp / sub).mkdir()
        done = 0

        def chunk_done(n: int) -> None:
            nonlocal done
            done += n
            if progress is not None:
                progress(min(done * config.chunk, config.count))

        tasks = [ChunkTask(config, c, tmp, worker) for c in chunks]
        try:
            counts = run_tasks(write_chunk_task, tasks, executor, chunk_done)
        finally:
            release_shared_renderer()
        index = {
            "kind": DATASET_KIND,
            "seed": config.seed,
            "count": config.count,
            "size": [config.width, config.height],
            "config": _config_dict(config),
            "background_sources": (
                None if config.backgrounds is None else background_sources(Path(config.backgrounds))
            ),
            "cable_counts": [n for c in counts for n in c],
        }
        write_json(tmp / INDEX_FILE, index)
    return Path(out)


@dataclass(frozen=True)
class MaskDataset:
    """A mask dataset on disk: its folder, seed, size, image count and scene kind."""

    root: Path
    seed: int
    count: int
    width: int
    height: int
    scenes: str = "random"

    def image_path(self, index: int) -> Path:
        return self.root / "images" / _file_name(index)

    def mask_path(self, index: int) -> Path:
        return self.root / "masks" / _file_name(index)

    def instances_path(self, index: int) -> Path:
        return self.root / "instances" / _file_name(index)

    def load(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Image ``index`` as ``(rgb (H, W, 3) uint8, mask (H, W) bool)``."""
        if not 0 <= index < self.count:
            raise InputError(f"{self.root}: image index {index} outside 0..{self.count - 1}")
        return read_image_rgb(self.image_path(index)), read_mask(self.mask_path(index))


def read_mask_dataset(root: Path) -> MaskDataset:
    """Open a mask dataset folder written by :func:`write_mask_dataset`.

    Raises
    ------
    FormatError
        When the folder or its index is missing or not a mask dataset.
    """
    root = Path(root)
    index_path = root / INDEX_FILE
    if not index_path.is_file():
        raise FormatError(f"{root}: not a mask dataset ({INDEX_FILE} is missing)")
    index = read_json(index_path)
    try:
        if index["kind"] != DATASET_KIND:
            raise FormatError(f"{index_path}: kind is {index['kind']!r}, expected {DATASET_KIND!r}")
        count, seed = int(index["count"]), int(index["seed"])
        width, height = (int(v) for v in index["size"])
        config = index.get("config")
        scenes = str(config.get("scenes", "random")) if isinstance(config, dict) else "random"
    except (KeyError, TypeError, ValueError):
        raise FormatError(f"{index_path}: expected kind, count, seed and size [w, h]") from None
    missing = [p for p in (root / "images", root / "masks") if not p.is_dir()]
    if missing:
        raise FormatError(f"{root}: {missing[0].name}/ is missing")
    return MaskDataset(root, seed, count, width, height, scenes)

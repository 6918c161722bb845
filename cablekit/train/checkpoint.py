"""Training checkpoints: everything a later run needs to go on exactly where one stopped.

``--init`` starts a new schedule from an exported model; a checkpoint instead
holds the network's parameters and batch-norm statistics, the optimiser's
moments, the step, the learning-rate schedule's config, both random
generators (numpy's batch sampler and torch's) and the training record. A
run resumed from it draws the same batches and takes the same steps as one
that never stopped, so a long recipe can be split into runs of any length
(``cablekit train mask --resume``, with ``--minutes`` to end each run).

The file is ``<model>.ckpt`` beside the exported model, written through a
temporary name so an interrupted write leaves the previous one.
"""

from __future__ import annotations

from pathlib import Path

from cablekit.errors import FormatError, InputError

#: ``kind`` of a cablekit training checkpoint.
CHECKPOINT_KIND = "cablekit-mask-training-checkpoint"


def checkpoint_path(model: Path) -> Path:
    """Where the checkpoint of the model file ``model`` goes: ``<model>.ckpt``."""
    return Path(model).with_suffix(".ckpt")


def save_checkpoint(torch, path: Path, state: dict) -> None:
    """Write ``state`` (see :func:`training_state`) to ``path`` atomically."""
    tmp = path.with_name(path.name + ".partial")
    torch.save({"kind": CHECKPOINT_KIND, **state}, tmp)
    tmp.replace(path)


def training_state(torch, model, optimiser, step: int, rng, record: dict, frozen: bool) -> dict:
    """The state of a run after ``step`` steps (``rng``: the numpy batch generator)."""
    return {
        "step": step,
        "model": model.state_dict(),
        "optimiser": optimiser.state_dict(),
        "numpy_rng": rng.bit_generator.state,
        "torch_rng": torch.get_rng_state(),
        "record": record,
        "frozen": frozen,
    }


def load_checkpoint(torch, path: Path) -> dict:
    """Read a checkpoint :func:`save_checkpoint` wrote.

    Raises
    ------
    InputError
        When the file is missing.
    FormatError
        When it is not a cablekit training checkpoint.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--resume {path}: no such checkpoint")
    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # torch raises pickle, zip and runtime errors
        raise FormatError(f"{path}: cannot read the checkpoint ({exc})") from None
    if not isinstance(state, dict) or state.get("kind") != CHECKPOINT_KIND:
        raise FormatError(f"{path}: not a cablekit training checkpoint")
    return state


def check_same_data(state: dict, data: list[dict], path: Path) -> None:
    """Refuse to resume on other datasets than the checkpoint's (by seed, count, size, kind)."""

    def key(rows: list[dict]) -> list[tuple]:
        return [(r["seed"], r["count"], tuple(r["size"]), r["scenes"]) for r in rows]

    if key(state["record"]["data"]) != key(data):
        raise InputError(
            f"--resume {path}: the checkpoint was trained on other datasets "
            f"({[r['path'] for r in state['record']['data']]}); give the same --data"
        )

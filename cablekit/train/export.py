"""ONNX export of a trained CableNet, its sha256 and the training record beside it."""

from __future__ import annotations

import copy
import hashlib
import warnings
from pathlib import Path

from cablekit.errors import FormatError, InputError
from cablekit.io.images import atomic_path
from cablekit.io.jsonio import read_json, write_json

#: ONNX input and output names (the inference side reads them).
INPUT_NAME, OUTPUT_NAME = "rgb", "probability"
#: The ``kind`` of a training record.
MODEL_KIND = "cablekit-cable-mask-model"


def file_sha256(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def record_path(model_path: Path) -> Path:
    """``model.onnx`` -> ``model.json``."""
    return Path(model_path).with_suffix(".json")


def sha256_path(model_path: Path) -> Path:
    """``model.onnx`` -> ``model.onnx.sha256``."""
    p = Path(model_path)
    return p.with_name(p.name + ".sha256")


def is_cablekit_model(out: Path) -> bool:
    """Whether ``out`` is a model file cablekit trained: its record beside it
    (:func:`record_path`) is a training record naming the file's sha256."""
    try:
        record = read_json(record_path(out))
        digest = file_sha256(out)
    except (FormatError, OSError):
        return False
    return (
        isinstance(record, dict)
        and record.get("kind") == MODEL_KIND
        and (record.get("sha256") == digest)
    )


def check_model_target(out: Path) -> None:
    """Raise :class:`InputError` unless training may write ``out``, its record, its hash and its
    checkpoint: none of them exists, or ``out`` is a model cablekit trained
    (:func:`is_cablekit_model`)."""
    from cablekit.train.checkpoint import checkpoint_path

    out = Path(out)
    files = (out, record_path(out), sha256_path(out), checkpoint_path(out))
    present = [p for p in files if p.exists()]
    if present and not is_cablekit_model(out):
        raise InputError(
            f"--out {out}: {present[0]} exists and is not a model cablekit trained; refusing "
            "to overwrite it: remove it or choose another --out"
        )


def export_onnx(torch, model, out: Path, check_size: int = 96) -> None:
    """Export ``model`` (probabilities, dynamic H and W) to ``out`` and check it against torch.

    Writes ``out`` and ``out.sha256`` atomically. Raises ``RuntimeError`` when
    onnxruntime's output differs from torch's by more than 1e-4.
    """
    import numpy as np
    import onnxruntime as ort

    net = copy.deepcopy(model).eval().to(memory_format=torch.contiguous_format)
    x = torch.rand(1, 3, check_size, check_size + 32, generator=torch.Generator().manual_seed(0))
    with atomic_path(Path(out)) as tmp, warnings.catch_warnings():
        # the TorchScript exporter (dynamo=False) is deprecated but needs no onnxscript
        warnings.simplefilter("ignore", DeprecationWarning)
        torch.onnx.export(
            net,
            (x,),
            str(tmp),
            input_names=[INPUT_NAME],
            output_names=[OUTPUT_NAME],
            dynamic_axes={
                INPUT_NAME: {2: "height", 3: "width"},
                OUTPUT_NAME: {2: "height", 3: "width"},
            },
            opset_version=17,
            dynamo=False,
        )
        session = ort.InferenceSession(str(tmp), providers=["CPUExecutionProvider"])
        with torch.no_grad():
            expected = net(x).numpy()
        got = session.run(None, {INPUT_NAME: x.numpy()})[0]
        if not np.allclose(got, expected, atol=1e-4):
            raise RuntimeError(
                f"ONNX export differs from torch by {np.abs(got - expected).max():.2e}"
            )
    digest = file_sha256(out)
    with atomic_path(sha256_path(out)) as tmp:
        tmp.write_text(f"{digest}  {Path(out).name}\n")


def write_record(out: Path, record: dict) -> None:
    """Write the training record, with the model's sha256, to ``<out>.json``."""
    write_json(record_path(out), {**record, "model": Path(out).name, "sha256": file_sha256(out)})

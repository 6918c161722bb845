"""Training the cable mask: a tiny run (skipped without PyTorch) and the missing-torch error."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from cablekit.errors import MissingDependencyError


def test_missing_torch_names_the_extra(monkeypatch):
    from cablekit.train import require_torch

    monkeypatch.setitem(sys.modules, "torch", None)
    with pytest.raises(MissingDependencyError, match=r"cablekit\[train\]"):
        require_torch()


def test_tiny_training_run_is_reproducible_and_exports(tmp_path):
    pytest.importorskip("torch", reason="training needs PyTorch (pip install 'cablekit[train]')")
    from cablekit.detect.learned import CableMaskModel
    from cablekit.io.jsonio import read_json
    from cablekit.sim.masks import MaskDatasetConfig, read_mask_dataset, write_mask_dataset
    from cablekit.train.data import AugmentConfig
    from cablekit.train.mask import TrainConfig, train_mask_model

    data = tmp_path / "data"
    write_mask_dataset(data, MaskDatasetConfig(count=4, width=64, height=64, seed=11))
    config = TrainConfig(
        steps=3,
        batch=2,
        eval_every=3,
        holdout=0.25,
        widths=(4, 4, 8, 8, 8),
        augment=AugmentConfig(crop=32),
    )
    records = []
    for run in ("a", "b"):
        out = tmp_path / run / "m.onnx"
        records.append(train_mask_model([read_mask_dataset(data)], out, config))
        assert out.is_file() and (tmp_path / run / "m.onnx.sha256").is_file()
        saved = read_json(tmp_path / run / "m.json")
        assert saved["steps_done"] == 3 and saved["holdout_images"] == 1
        assert saved["data"][0]["seed"] == 11
        prob = CableMaskModel(out).probability(np.zeros((40, 50, 3), np.uint8))
        assert prob.shape == (40, 50)
    # seeded: the same loss and held-out IoU both times
    assert records[0]["history"][-1]["loss"] == pytest.approx(records[1]["history"][-1]["loss"])
    assert records[0]["holdout"]["pooled_iou"] == pytest.approx(records[1]["holdout"]["pooled_iou"])

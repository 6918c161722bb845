"""DIS runs on the sequence's task-board crop scaled 1.5x (the paper's ROI) in segment,
evaluate and explore (issue 12 item 4); the whole image only on request (``--no-crop``)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from tiny_sim import tiny_sequence_dir

import cablekit.flow as flow_module
from cablekit.cli import main
from cablekit.evaluate import EvaluationOptions
from cablekit.evaluate.jobs import SegmentTask, segment_one
from cablekit.flow import CroppedFlow, DISFlow, sequence_flow_estimator
from cablekit.interactive.result_folder import RESULT_FILE
from cablekit.io import read_sequence
from cablekit.sequence import ImageCrop


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tiny_sequence_dir(tmp_path_factory)
    return folder, read_sequence(folder)


def test_simulated_sequences_carry_the_board_crop_scaled_1_5(tiny):
    _, seq = tiny
    crop = seq.metadata.crop
    assert crop is not None and crop.scale_factor == 1.5
    w, h = seq.metadata.image_size
    assert 0 < crop.size[0] < w and 0 < crop.size[1] < h


def test_sequence_flow_estimator_runs_dis_on_the_scaled_crop(tiny):
    folder, seq = tiny
    flow = sequence_flow_estimator("dis", folder, seq.metadata.crop)
    assert isinstance(flow, CroppedFlow) and isinstance(flow.estimator, DISFlow)
    target = seq.target_frame().rgb
    field = flow(target, seq[0].rgb)
    h, w = target.shape[:2]
    valid = flow.valid_mask(h, w)
    x, y = seq.metadata.crop.origin
    cw, ch = seq.metadata.crop.size
    assert valid.sum() == cw * ch and valid[y : y + ch, x : x + cw].all()
    assert not np.any(field[~valid])
    assert sequence_flow_estimator("oracle", folder, seq.metadata.crop).name == "oracle"


def test_segment_records_the_flow_crop(tiny, tmp_path):
    folder, seq = tiny
    crop = seq.metadata.crop
    assert main(["segment", str(folder), "--out", str(tmp_path / "a")]) == 0
    doc = json.loads((tmp_path / "a" / RESULT_FILE).read_text())
    assert doc["extra"]["flow_crop"] == {
        "origin": list(crop.origin),
        "size": list(crop.size),
        "scale_factor": 1.5,
    }
    assert main(["segment", str(folder), "--out", str(tmp_path / "b"), "--no-crop"]) == 0
    doc = json.loads((tmp_path / "b" / RESULT_FILE).read_text())
    assert doc["extra"]["flow_crop"] is None


def test_evaluation_jobs_run_the_flow_on_the_crop(tiny, tmp_path, monkeypatch):
    folder, seq = tiny
    seen: list[ImageCrop | None] = []
    real = flow_module.sequence_flow_estimator

    def spy(name, sequence_dir, crop=None, **options):
        seen.append(crop)
        return real(name, sequence_dir, crop, **options)

    monkeypatch.setattr(flow_module, "sequence_flow_estimator", spy)
    options = EvaluationOptions(flow="dis", arm_masks="on", photometric_max=30.0)
    assert segment_one(SegmentTask(folder, tmp_path / "cache", options)) == seq.name
    assert seen == [seq.metadata.crop]
    assert seen[0].scale_factor == 1.5

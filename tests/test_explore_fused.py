"""``explore --flow dis`` segments with the fused method (issue 12 item 5), on a tiny scene."""

from __future__ import annotations

import numpy as np
import pytest
from tiny_sim import TINY

from cablekit.detect.prior import cable_prior
from cablekit.errors import InputError
from cablekit.explore import EXPLORATION_DIR, ExploreConfig, explore, write_exploration_report
from cablekit.explore.config import default_method, default_segmentation
from cablekit.explore.report import segmentation_method
from cablekit.flow import CroppedFlow, sequence_flow_estimator
from cablekit.interactive import FUSED_THRESHOLDS, SegmentationConfig, segment_sequence
from cablekit.interactive.result import prior_gate
from cablekit.io import BUFFERS_DIR, read_mask, read_sequence


def test_method_follows_the_flow_and_can_be_chosen():
    dis = ExploreConfig(cables=1, flow="dis")
    assert dis.method == "mcor_prior" and dis.prior == "model"
    assert dis.segmentation == SegmentationConfig.fused()
    assert dis.segmentation.c0_min == FUSED_THRESHOLDS["c0_min"]
    assert dis.segmentation.grow_c0_min == FUSED_THRESHOLDS["grow_c0_min"]
    assert dis.segmentation.prior_min == FUSED_THRESHOLDS["prior_min"]
    assert dis.segmentation.photometric_max == 30.0 and dis.segmentation.use_arm_masks is None
    oracle = ExploreConfig(cables=1, flow="oracle")
    assert oracle.method == "mcor" and oracle.segmentation == SegmentationConfig.from_beta(0.4)
    plain = ExploreConfig(cables=1, flow="dis", method="mcor")
    assert plain.segmentation.c0_min == 0.18 and plain.segmentation.grow_c0_min is None
    assert default_method("dis") == "mcor_prior" and default_method("oracle") == "mcor"
    assert default_segmentation("mcor").r2_min == 0.86
    # the prior is part of the fingerprint of a run that reads it: the fused method's, the
    # checked sampler's (the default); MCor with the paper's sampler reads none
    assert "prior" in dis.fingerprint() and "prior" in oracle.fingerprint()
    paper = ExploreConfig(cables=1, flow="oracle", proposal_sampler="paper")
    assert "prior" not in paper.fingerprint()
    assert dis.fingerprint()["method"] == "mcor_prior"
    with pytest.raises(InputError, match="method: expected one of mcor, mcor_prior"):
        ExploreConfig(cables=1, method="mseg")
    with pytest.raises(InputError, match="prior: expected one of model, truth"):
        ExploreConfig(cables=1, flow="dis", prior="none")


def test_segmentation_method_names():
    assert segmentation_method({}) == "mcor"
    assert segmentation_method({"method": "mcor"}) == "mcor"
    fused = {"method": "mcor_prior", "prior": "truth", "segmentation": {"grow_c0_min": 0.1}}
    assert segmentation_method(fused) == "mcor_prior (prior truth, grown)"
    fused["segmentation"] = {"grow_c0_min": None}
    assert segmentation_method(fused) == "mcor_prior (prior truth)"


@pytest.fixture(scope="module")
def fused_run(tmp_path_factory):
    root = tmp_path_factory.mktemp("explore_fused")
    config = ExploreConfig(
        cables=1, max_grasps=1, width=320, height=180, interaction=TINY, seed=0, flow="dis"
    )
    records = explore(root, config)
    return root, config, records


def test_dis_exploration_records_and_uses_the_fused_method(fused_run, tmp_path):
    root, config, records = fused_run
    record = records[0]
    assert record.config["method"] == "mcor_prior" and record.config["prior"] == "model"
    assert record.config["segmentation"]["c0_min"] == FUSED_THRESHOLDS["c0_min"]
    name = record.sequences[0]
    folder = root / BUFFERS_DIR / name
    written = [
        read_mask(root / EXPLORATION_DIR / record.name / f"{name}_mcor_action{a}.png")
        for a in range(2)
    ]
    # the written masks are the fused method's, recomputed here from the written sequence
    seq = read_sequence(folder)
    flow = sequence_flow_estimator("dis", folder, seq.metadata.crop)
    assert isinstance(flow, CroppedFlow) and flow.crop.scale_factor == 1.5
    result = segment_sequence(seq, flow, config.segmentation)
    result.prior = cable_prior("model", seq.target_frame().rgb, folder, name)
    fused = result.masks("mcor_prior", config.segmentation)
    mcor = result.masks("mcor", SegmentationConfig.from_beta(0.4))
    assert result.config.use_arm_masks is True  # "auto" with the simulator's arm masks
    for w, f in zip(written, fused, strict=True):
        np.testing.assert_array_equal(w, f)
    gate = prior_gate(result.prior, config.segmentation.prior_min)
    assert all(not (m & ~gate).any() for m in written)
    assert any(w.any() for w in written)
    assert any((w != m).any() for w, m in zip(written, mcor, strict=True))
    summary = write_exploration_report(root, tmp_path / "report")
    method = "mcor_prior (prior model" + (
        ", grown)" if FUSED_THRESHOLDS["grow_c0_min"] is not None else ")"
    )
    assert summary["method"] == method
    text = (tmp_path / "report" / "multigrasp.md").read_text()
    assert f"segmented with {method}, `dis` flow at 320x180" in text

"""``cablekit segment``'s defaults: the combination chosen on validation with DIS flow (issue 12),
Table III with ``--beta`` or another flow; ``result.json`` records which."""

from __future__ import annotations

import json

import pytest
from synthetic import write_synthetic_sequence
from tiny_sim import tiny_sequence_dir

from cablekit.cli import main
from cablekit.detect.learned.model import PRIOR_MODEL_FILE, expected_sha256
from cablekit.detect.prior import PRIOR_KEPT_MIN
from cablekit.interactive import SEGMENT_DEFAULT, SegmentationConfig
from cablekit.interactive.result_folder import RESULT_FILE, read_votes


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return tiny_sequence_dir(tmp_path_factory)


def _run(tiny, out, *extra):
    assert main(["segment", str(tiny), "--out", str(out), *extra]) == 0
    return json.loads((out / RESULT_FILE).read_text())


def test_default_is_the_validated_combination(tiny, tmp_path):
    doc = _run(tiny, tmp_path / "a")
    method, prior = SEGMENT_DEFAULT
    assert doc["extra"]["combination"] == {
        "method": method, "prior": prior, "thresholds": "validated-dis", "fallback": None
    }  # fmt: skip
    assert doc["method"] == method and doc["prior"]["source"] == prior
    if prior == "model":  # how the learned prior ran, beside the model's checksum
        settings = doc["extra"]["prior_model"]
        assert (settings["working_width"], settings["max_enlarge"]) == (960, 1.5)
        assert settings["mirrors"] == ["horizontal", "vertical"]
        assert settings["model_sha256"] == expected_sha256(PRIOR_MODEL_FILE)
    cfg = SegmentationConfig.fused() if method == "mcor_prior" else SegmentationConfig.dis_mcor()
    assert doc["parameters"]["c0_min"] == cfg.c0_min and doc["parameters"]["r2_min"] == cfg.r2_min
    assert doc["parameters"]["use_arm_masks"] is True  # "auto" with the simulator's arm masks


def test_beta_gives_the_table_iii_row(tiny, tmp_path):
    doc = _run(tiny, tmp_path / "b", "--beta", "0.3")
    assert doc["extra"]["combination"]["thresholds"] == "table-iii"
    assert (doc["parameters"]["c0_min"], doc["parameters"]["r2_min"]) == (0.36, 0.92)


def test_a_prior_uses_the_fused_thresholds(tiny, tmp_path):
    doc = _run(tiny, tmp_path / "c", "--prior", "truth")
    assert doc["extra"]["combination"] == {
        "method": "mcor_prior", "prior": "truth", "thresholds": "validated-dis", "fallback": None
    }  # fmt: skip
    fused = SegmentationConfig.fused()
    assert doc["parameters"]["c0_min"] == fused.c0_min
    assert doc["parameters"]["prior_min"] == fused.prior_min
    names = ("grow_c0_min", "grow_r2_min", "grow_occluded", "grow_colour", "grow_colour_share")
    assert [doc["parameters"][k] for k in names] == [getattr(fused, k) for k in names]
    assert fused.grow_occluded is not None and fused.grow_colour is not None
    # explicit thresholds still win over the defaults
    doc = _run(tiny, tmp_path / "d", "--prior", "truth", "--c0-min", "0.5", "--grow-bounds", "0.1", "0.3")
    assert doc["parameters"]["c0_min"] == 0.5
    assert (doc["parameters"]["grow_c0_min"], doc["parameters"]["grow_r2_min"]) == (0.1, 0.3)
    doc = _run(tiny, tmp_path / "h", "--prior", "truth", "--grow-occluded", "off",
               "--grow-colour", "20")  # fmt: skip
    assert (doc["parameters"]["grow_occluded"], doc["parameters"]["grow_colour"]) == (None, 20.0)
    assert doc["parameters"]["grow_c0_min"] == fused.grow_c0_min
    doc = _run(tiny, tmp_path / "i", "--prior", "truth", "--no-grow")
    assert (doc["parameters"]["grow_c0_min"], doc["parameters"]["grow_occluded"]) == (None, None)


def test_bad_growing_options_are_one_line_errors(tiny, tmp_path, capsys):
    base = ["segment", str(tiny), "--out", str(tmp_path / "x"), "--prior", "truth"]
    assert main([*base, "--grow-occluded", "2"]) == 2
    assert "--grow-occluded: expected a value in [0, 1], got 2.0" in capsys.readouterr().err
    for bad, message in (
        (["--grow-colour", "-1"], "expected a non-negative number or 'off', got '-1'"),
        (["--grow", "0.1", "0.2"], "unrecognized arguments: 0.1 0.2 (see cablekit segment --help)"),
    ):
        with pytest.raises(SystemExit) as exc:
            main([*base, *bad])
        assert exc.value.code == 2 and message in capsys.readouterr().err
    assert main([*base, "--grow-bounds", "0.1", "0.2", "--no-grow"]) == 2
    assert "--grow-bounds: not allowed with --no-grow" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_another_flow_keeps_table_iii(tiny, tmp_path):
    doc = _run(tiny, tmp_path / "e", "--flow", "farneback")
    assert doc["extra"]["combination"] == {
        "method": "mcor", "prior": "none", "thresholds": "table-iii", "fallback": None
    }  # fmt: skip
    assert (doc["parameters"]["c0_min"], doc["parameters"]["r2_min"]) == (0.18, 0.86)


def test_a_prior_that_sees_no_cable_warns_and_none_segments(tiny, tmp_path, capsys):
    """The tiny sequence's cable is 1 px wide and broken: the model prior sees none of it, so the
    default segments nothing and says so; --prior none segments with MCor alone."""
    doc = _run(tiny, tmp_path / "g")
    assert doc["votes"]["union_pixels"] == 0
    err = capsys.readouterr().err
    assert "warning: the cable prior removed all" in err and "--prior none" in err
    plain = _run(tiny, tmp_path / "h", "--prior", "none")
    assert plain["method"] == "mcor" and plain["votes"]["union_pixels"] > 0
    assert "warning" not in capsys.readouterr().err


def test_the_default_falls_back_to_mcor_where_the_model_does_not_see_the_cable(tmp_path, capsys):
    """Hand-made drawn cables (dashed stripes on a saturated noise board): the shipped model
    sees none of them, so the default gives MCor's result, says so and records it; an explicit
    --prior model keeps the prior method, whose regional fallback keeps MCor's regions."""
    seq = write_synthetic_sequence(tmp_path / "seq")
    moved = seq.moved
    doc = _run(seq.path, tmp_path / "a")
    fallback = doc["extra"]["combination"]["fallback"]
    assert doc["method"] == "mcor" and fallback["method"] == "mcor"
    assert fallback["prior_kept_share"] < PRIOR_KEPT_MIN and fallback["mcor_pixels"] > 1000
    dis = SegmentationConfig.dis_mcor()
    assert (doc["parameters"]["c0_min"], doc["parameters"]["r2_min"]) == (dis.c0_min, dis.r2_min)
    assert "the model does not see this cable" in capsys.readouterr().err
    votes = read_votes(tmp_path / "a") > 0
    assert (votes & moved).sum() / moved.sum() > 0.9  # measured 0.985
    assert (votes & moved).sum() / votes.sum() > 0.85  # measured 0.948
    assert doc["extra"]["regional_fallback"] is None  # mcor's result: no fused mask
    kept = _run(seq.path, tmp_path / "b", "--prior", "model")
    assert kept["method"] == "mcor_prior" and kept["extra"]["combination"]["fallback"] is None
    regional = kept["extra"]["regional_fallback"]
    assert (regional["kept_below"], regional["min_pixels"]) == (0.35, 200)
    assert sum(regional["pixels"]) > 0.95 * sum(a["mask_pixels"] for a in doc["actions"])
    assert kept["votes"]["union_pixels"] > 0.95 * votes.sum()  # measured 4786 of 4790
    assert "(regional fallback)" in capsys.readouterr().err

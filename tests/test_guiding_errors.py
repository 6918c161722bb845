"""Errors that say what to do: a dataset where a sequence is expected, a sequence without the
ground-truth flow that --flow oracle needs, masks named but missing, verdicts on few sequences."""

from __future__ import annotations

import shutil

import pytest
from robustness_cases import _write_dataset, _write_multiview
from tiny_sim import tiny_sequence_dir

from cablekit.cli import main
from cablekit.evaluate.outputs import sample_size_caveat
from cablekit.io.multiview import read_multiview


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    return tiny_sequence_dir(tmp_path_factory)


@pytest.mark.parametrize("command", ["segment", "info", "flow"])
def test_a_dataset_root_names_its_sequences(sequence, tmp_path, capsys, command):
    root = tmp_path / "data"
    _write_dataset(sequence, root)
    args = [command, str(root)] + ([] if command == "info" else ["--out", str(tmp_path / "o")])
    assert main(args) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert err == (
        f"cablekit {command}: error: {root}: a dataset, not a sequence; name one of its "
        f"sequences, e.g. {root / 'motion_correlation_buffers' / 'sim_t'} (sequences: sim_t, sim_v)"
    )
    assert not (tmp_path / "o").exists()


def test_oracle_flow_on_a_sequence_without_it_says_what_to_simulate(sequence, tmp_path, capsys):
    seq = tmp_path / "seq"
    shutil.copytree(sequence, seq)  # simulated with --flow-every 0: no flow files
    assert main(["segment", str(seq), "--out", str(tmp_path / "o"), "--flow", "oracle"]) == 2
    err = capsys.readouterr().err.splitlines()[-1]
    assert err.endswith(
        f"{seq / 'ground_truth'}: no ground-truth flow files; --flow oracle needs it for every "
        "image (cablekit simulate sequence --flow-every 1); --flow dis needs none"
    )


def test_masks_named_but_removed_are_replaced_by_the_default_source(tmp_path, capsys):
    capture = tmp_path / "capture"
    _write_multiview(capture)
    shutil.rmtree(capture / "masks")
    found = read_multiview(capture)
    assert found.masks == [None] * 5
    assert [p.name for p in found.missing_masks] == [f"view_{i:03d}.png" for i in range(5)]
    assert main(["reconstruct", str(capture), "--out", str(tmp_path / "r")]) == 0
    err = capsys.readouterr().err
    assert "reconstruct: 5 views from" in err and "(5 without a mask: learned masks)" in err
    assert "warning: 5 mask files that cameras.json names do not exist" in err
    assert (tmp_path / "r" / "spline.json").is_file()


def test_verdicts_on_few_sequences_carry_a_warning():
    assert sample_size_caveat({"validation": 10, "test": 12}) is None
    assert sample_size_caveat({"validation": 1, "test": 40}) == (
        "warning: 1 validation and 40 test sequences are too few for these verdicts (one "
        "sequence can turn them); use 10 or more of each"
    )

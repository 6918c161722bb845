"""The oracle estimator reads ground-truth Middlebury .flo files of a sequence."""

from __future__ import annotations

import numpy as np
import pytest

from cablekit.errors import FormatError, InputError
from cablekit.flow import ground_truth_flow_path, make_flow_estimator


def write_middlebury_flo(path, flow):
    """Write ``flow`` in the Middlebury layout: b'PIEH', int32 w, h, float32 (u, v) by row."""
    h, w = flow.shape[:2]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        fh.write(b"PIEH")
        fh.write(np.array([w, h], "<i4").tobytes())
        fh.write(flow.astype("<f4").tobytes())


def test_oracle_returns_the_stored_flow_and_marks_unknown_pixels(tmp_path):
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(6, 8, 2)).astype(np.float32)
    stored = truth.copy()
    stored[2, 3] = 1e10  # Middlebury's unknown flow
    path = tmp_path / "ground_truth" / "flow_00000007.flo"
    write_middlebury_flo(path, stored)
    assert ground_truth_flow_path(tmp_path, 7) == path

    oracle = make_flow_estimator("oracle", sequence_dir=tmp_path)
    assert oracle.name == "oracle"
    images = np.zeros((6, 8, 3), np.uint8)
    flow = oracle(images, images, index=7)
    expected = truth.copy()
    expected[2, 3] = 0.0
    np.testing.assert_array_equal(flow, expected)
    valid = oracle.valid_mask(6, 8)
    assert not valid[2, 3] and valid.sum() == 6 * 8 - 1


def test_oracle_missing_file_says_what_to_simulate(tmp_path):
    oracle = make_flow_estimator("oracle", sequence_dir=tmp_path)
    images = np.zeros((6, 8, 3), np.uint8)
    with pytest.raises(FormatError, match=r"ground_truth: no ground-truth flow files; --flow oracle"):
        oracle(images, images, index=3)
    for index in (0, 5):
        write_middlebury_flo(tmp_path / "ground_truth" / f"flow_{index:08d}.flo", np.zeros((6, 8, 2)))
    with pytest.raises(FormatError) as error:
        oracle(images, images, index=3)
    assert str(error.value) == (
        f"{tmp_path / 'ground_truth'}: no ground-truth flow of image 3: the sequence has it for 2 "
        "images only (simulated with --flow-every above 1); --flow oracle needs it for every image "
        "(cablekit simulate sequence --flow-every 1); --flow dis needs none"
    )


def test_oracle_needs_the_index_and_matching_sizes(tmp_path):
    write_middlebury_flo(tmp_path / "ground_truth" / "flow_00000000.flo", np.zeros((6, 8, 2)))
    oracle = make_flow_estimator("oracle", sequence_dir=tmp_path)
    with pytest.raises(InputError, match="index"):
        oracle(np.zeros((6, 8, 3), np.uint8), np.zeros((6, 8, 3), np.uint8))
    with pytest.raises(FormatError, match="8x6"):
        oracle(np.zeros((7, 8, 3), np.uint8), np.zeros((7, 8, 3), np.uint8), index=0)


def test_oracle_rejects_a_missing_sequence_folder(tmp_path):
    with pytest.raises(InputError, match="nowhere"):
        make_flow_estimator("oracle", sequence_dir=tmp_path / "nowhere")


def test_oracle_reads_compressed_flow_first(tmp_path):
    from cablekit.io import write_flow_npz

    rng = np.random.default_rng(2)
    truth = (rng.normal(size=(6, 8, 2)) * 3).astype(np.float32)
    valid = np.ones((6, 8), bool)
    valid[1, 2] = False
    write_middlebury_flo(tmp_path / "ground_truth" / "flow_00000004.flo", np.zeros((6, 8, 2)))
    step = write_flow_npz(tmp_path / "ground_truth" / "flow_00000004.npz", truth, valid)
    assert ground_truth_flow_path(tmp_path, 4).name == "flow_00000004.npz"
    oracle = make_flow_estimator("oracle", sequence_dir=tmp_path)
    images = np.zeros((6, 8, 3), np.uint8)
    flow = oracle(images, images, index=4)
    assert np.abs(flow - np.where(valid[..., None], truth, 0)).max() <= step / 2
    assert flow[1, 2].tolist() == [0.0, 0.0] and step == 2.0**-12
    np.testing.assert_array_equal(oracle.valid_mask(6, 8), valid)

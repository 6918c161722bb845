"""The package layout (issue 15): no import against the layer order, one SVD axis, one threshold."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from cablekit.camera import principal_axis
from cablekit.errors import InputError

ROOT = Path(__file__).resolve().parent.parent


def _import_graph():
    spec = importlib.util.spec_from_file_location("import_graph", ROOT / "tools" / "import_graph.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_no_back_arrows_in_the_layer_order():
    graph = _import_graph()
    assert graph.back_arrows(ROOT / "cablekit") == []
    # the one the issue found, and what the checker says about such an import
    assert graph.layer_of("cablekit.io.results") < graph.layer_of("cablekit.interactive.result")
    assert graph.layer_of("cablekit.explore.loop") > graph.layer_of("cablekit.evaluate.runner")


def test_import_graph_finds_a_back_arrow(tmp_path):
    graph = _import_graph()
    pkg = tmp_path / "cablekit"
    (pkg / "io").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "io" / "__init__.py").write_text("")
    (pkg / "io" / "bad.py").write_text(
        "def f():\n    from cablekit.interactive.result import union\n    from ..camera import x\n"
    )
    assert graph.back_arrows(pkg) == [
        "cablekit/io/bad.py:2: cablekit.io.bad -> cablekit.interactive.result"
    ]


def test_files_stay_small():
    sizes = {p: len(p.read_text().splitlines()) for p in (ROOT / "cablekit" / "explore").glob("*.py")}
    assert max(sizes.values()) <= 400
    assert len((ROOT / "cablekit" / "commands" / "evaluate.py").read_text().splitlines()) <= 150


def test_principal_axis_sign_convention():
    pts = np.array([[0.0, 0.0, 0.0], [-1.0, -2.0, 0.0], [1.0, 2.0, 0.0]])
    np.testing.assert_allclose(principal_axis(pts), np.array([1.0, 2.0, 0.0]) / np.sqrt(5.0))
    np.testing.assert_allclose(principal_axis(-pts[:, :2]), np.array([1.0, 2.0]) / np.sqrt(5.0))
    # the largest-magnitude component is positive, the others keep their relative sign
    np.testing.assert_allclose(principal_axis([[0, 0], [-3, 1], [3, -1]]), [3, -1] / np.sqrt(10.0))
    np.testing.assert_allclose(principal_axis([[0, 0], [1, -3], [-1, 3]]), [-1, 3] / np.sqrt(10.0))
    with pytest.raises(InputError, match="need at least 2 points"):
        principal_axis(np.zeros((1, 3)))


def test_callers_keep_their_sign_conventions():
    from cablekit.multiview.trajectory import baseline_across_cable  # noqa: F401 (same helper)
    from cablekit.sequence import action_direction

    # first swing positive: the swing goes to -x first, so the axis is -x
    swing = np.array([[0, 0, 0], [-0.01, 0, 0], [-0.02, 0, 0], [0.01, 0, 0]], float)
    np.testing.assert_allclose(action_direction(swing), [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(action_direction(np.zeros((3, 3))), [1.0, 0.0, 0.0])


def test_one_thresholding_for_single_actions_and_stacks():
    from cablekit.evaluate.scores import SequenceScores, method_masks
    from cablekit.interactive.config import SegmentationConfig
    from cablekit.interactive.result import ActionResult, action_mask

    rng = np.random.default_rng(3)
    shape = (2, 5, 6)
    c0 = rng.normal(0, 0.6, shape).astype(np.float32)
    r2 = rng.uniform(0, 1, shape).astype(np.float32)
    count = rng.integers(0, 20, shape).astype(np.float32)
    std = rng.uniform(0, 0.01, shape).astype(np.float32)
    c0[0, 0, 0] = np.nan
    r2[1, 2, 3] = np.nan
    n = np.array([20, 16])
    scores = SequenceScores("s", np.zeros(shape[1:], bool), c0, r2, count, n, std)
    config = SegmentationConfig(c0_min=0.5, r2_min=0.4, tau_s=0.5, std_min=0.005)
    thresholds = {"mcor": {"c0_min": 0.5, "r2_min": 0.4}, "mseg": {"tau_s": 0.5},
                  "flowstd": {"std_min": 0.005}}  # fmt: skip
    for method, t in thresholds.items():
        stacked = method_masks(scores, method, t)
        for a in range(2):
            one = ActionResult(a, int(n[a]), c0[a], c0[a], r2[a], std[a], count[a])
            np.testing.assert_array_equal(action_mask(one, method, config), stacked[a])
    mcor = method_masks(scores, "mcor", thresholds["mcor"])
    assert not mcor[0, 0, 0] and not mcor[1, 2, 3]  # NaN never passes
    assert int(method_masks(scores, "mseg", {"tau_s": 0.5})[1].sum()) == int((count[1] > 8).sum())

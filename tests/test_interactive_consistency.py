"""Forward-backward flow consistency: the error, and exact exclusion of failing samples."""

import numpy as np
import pytest

from cablekit.errors import InputError
from cablekit.interactive.accumulator import ActionAccumulator
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.consistency import forward_backward_error, forward_backward_mismatch
from cablekit.interactive.pipeline import MetricDepth, SegmentationSession


def test_forward_backward_error_values():
    f = np.zeros((3, 4, 2), np.float32)
    f[..., 0] = 1.0  # everything one pixel right
    b = np.zeros((3, 4, 2), np.float32)
    b[..., 0] = -1.0  # and back
    b[1, 2] = (-1.0, 2.0)  # image k pixel (1, 2) maps 2 px down: error 2 for target (1, 1)
    err, inside = forward_backward_error(f, b, np.array([0, 5, 3, 7]))
    np.testing.assert_allclose(err, [0.0, 2.0, 0.0, 0.0], atol=1e-6)
    assert inside.tolist() == [True, True, False, False]  # column 3 + 1 leaves the image
    b2 = b.copy()
    b2[0, 1] = (-0.5, 0.0)  # half-pixel residual, bilinear at an exact pixel
    err2, _ = forward_backward_error(f, b2, np.array([0]))
    assert err2[0] == pytest.approx(0.5)
    fails = forward_backward_mismatch(f, b, np.array([0, 5, 3]), 1.0)
    assert fails.tolist() == [False, True, True]
    with pytest.raises(InputError, match="backward flow"):
        forward_backward_error(f, b[:2], np.array([0]))


def test_failing_samples_are_excluded_exactly():
    """fb_max gives the result of marking the failing samples invalid by hand."""
    rng = np.random.default_rng(1)
    shape = (8, 12)
    h, w = shape
    cfg = SegmentationConfig(fb_max=0.5)
    fb = ActionAccumulator(0, shape, cfg)
    ref = ActionAccumulator(0, shape, SegmentationConfig())
    bad_rows = {3: 4, 7: 2}  # sample -> the row whose backward flow misses by 3 px
    cols = np.arange(w)
    for k in range(14):
        d = 0.004 * np.sin(k / 2.0)
        flow = np.zeros((h, w, 2), np.float32)
        back = np.zeros((h, w, 2), np.float32)
        invalid = np.zeros(shape, bool)
        for row, gain in ((2, 1.0), (3, 0.8), (4, 0.6)):
            u = float(round(gain * 400 * d + rng.integers(-1, 2))) if k else 0.0
            flow[row, :, 0] = u
            target_cols = cols + int(u)
            inside = (target_cols >= 0) & (target_cols < w)
            back[row, target_cols[inside], 0] = -u
            if bad_rows.get(k) == row:
                back[row, :, 1] = 3.0
            if u != 0:
                invalid[row] = ~inside | (bad_rows.get(k) == row)
        fb.add(flow, d, 0.0025, backward=back)
        ref.add(flow, d, 0.0025, invalid=invalid if k else None)
    a, b = fb.result(), ref.result()
    for name in ("c0", "r2", "flow_std", "mseg_count", "valid_count"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-6, equal_nan=True)
    # row 2 loses sample 7 (the backward flow misses); row 4 was static at sample 3 (untested);
    # near the edges the matched point leaves the image
    assert a.valid_count[:, 5].tolist() == [14, 14, 13, 14, 14, 14, 14, 14]
    assert a.valid_count[2].tolist() == [9, 12, 13, 13, 13, 13, 13, 13, 13, 12, 11, 9]


def test_oracle_flow_has_no_backward_flow():
    class Oracle:
        name = "oracle"

        def __call__(self, target, image, index=None):
            return np.zeros((*target.shape[:2], 2), np.float32)

    with pytest.raises(InputError, match="needs a computed flow"):
        SegmentationSession(Oracle(), MetricDepth(400.0, 1.0), SegmentationConfig(fb_max=1.0))

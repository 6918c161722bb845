"""The two-stage streaming pipeline: offline, online, threaded, errors."""

from __future__ import annotations

import numpy as np
import pytest
from synthetic import SyntheticSpec, synthetic_frames

from cablekit.errors import InputError
from cablekit.interactive import (
    MetricDepth,
    SegmentationConfig,
    SegmentationSession,
    SessionOptions,
    segment_sequence,
)
from cablekit.interactive.result import ActionResult
from cablekit.sequence import Frame, in_memory_sequence, split_actions

SPEC = SyntheticSpec(size=(96, 72), focal=150.0, thickness=8, step=0.004, periods=2)


class TruthFlow:
    """Ground-truth flow of the synthetic frames, looked up by index (like the oracle)."""

    name = "truth"

    def __init__(self, flows, fail_at=None):
        self.flows = flows
        self.fail_at = fail_at
        self.calls = 0

    def __call__(self, target, image, *, index=None):
        self.calls += 1
        if index == self.fail_at:
            raise InputError(f"flow: frame {index} is broken")
        return self.flows[index]


@pytest.fixture(scope="module")
def synthetic():
    frames, truth, metadata = synthetic_frames(SPEC)
    return in_memory_sequence("synthetic", frames, metadata), truth


def assert_same(a: list[ActionResult], b: list[ActionResult]) -> None:
    assert [r.action for r in a] == [r.action for r in b]
    for x, y in zip(a, b, strict=True):
        assert x.n_samples == y.n_samples and x.indices == y.indices
        for name in ActionResult.IMAGES:
            np.testing.assert_allclose(getattr(x, name), getattr(y, name), rtol=1e-6, atol=1e-9)


def test_offline_threaded_equals_inline_and_segments_moved_cable(synthetic):
    sequence, truth = synthetic
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    seen = []
    threaded = segment_sequence(sequence, TruthFlow(truth["flows"]), None, metric, seen.append)
    inline = segment_sequence(
        sequence, TruthFlow(truth["flows"]), None, metric, options=SessionOptions(threaded=False)
    )
    assert_same(threaded.actions, inline.actions)
    plan = split_actions(sequence, 0.001)
    assert seen == list(range(1, sum(len(p) for p in plan) + 1))
    assert [r.indices for r in threaded.actions] == [tuple(p.indices) for p in plan]
    assert threaded.target_index == len(sequence) - 1
    assert threaded.image_size == SPEC.size and threaded.sequence == "synthetic"
    assert threaded.timings.frames == sum(len(p) for p in plan)
    assert threaded.timings.flow > 0 and threaded.timings.correlation > 0
    votes = threaded.votes("mcor")
    moved = truth["moved"]
    assert (votes[moved] == 2).mean() > 0.95  # exact flow: both actions vote for the cable
    assert (votes[~moved] == 0).all()
    mseg = threaded.votes("mseg")
    assert (mseg[truth["perturbed"]] >= 1).mean() > 0.5  # MSeg also takes the perturbed cable
    c0 = threaded.actions[1].c0[moved]
    assert 0.18 < c0.min() and 0.95 < c0.max() < 1.02  # c0 = att(s), 1 at the grasp


def test_online_frames_before_target_equal_offline(synthetic):
    sequence, truth = synthetic
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    offline = segment_sequence(sequence, TruthFlow(truth["flows"]), None, metric)
    frames = list(sequence)
    flow = TruthFlow(truth["flows"])
    session = SegmentationSession(flow, metric)
    kept = [session.add_frame(f) for f in frames[:-1]]
    assert flow.calls == 0  # nothing can flow before the target
    assert kept[:3] == [False, False, False]  # approach frames (action -1)
    session.set_target(frames[-1])
    online = session.result("synthetic")
    assert_same(online.actions, offline.actions)


def test_online_with_known_directions_streams_and_equals_offline(synthetic):
    sequence, truth = synthetic
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    offline = segment_sequence(sequence, TruthFlow(truth["flows"]), None, metric)
    directions = {p.action: p.direction for p in split_actions(sequence, 0.001)}
    flow = TruthFlow(truth["flows"])
    session = SegmentationSession(
        flow, metric, SegmentationConfig(), target=sequence.target_frame(), directions=directions
    )
    for frame in list(sequence)[:-1]:
        session.add_frame(frame)
    assert_same(session.result().actions, offline.actions)


def test_plan_drops_frames_outside_it(synthetic):
    sequence, truth = synthetic
    plan = split_actions(sequence, 0.001)
    session = SegmentationSession(
        TruthFlow(truth["flows"]),
        MetricDepth(SPEC.focal, SPEC.depth),
        target=sequence.target_frame(),
        plan=plan,
        options=SessionOptions(threaded=False),
    )
    assert session.add_frame(sequence[0]) is False  # approach
    assert session.add_frame(sequence[int(plan[0].indices[0])]) is True


@pytest.mark.parametrize("threaded", [True, False])
def test_flow_errors_reach_the_caller(synthetic, threaded):
    sequence, truth = synthetic
    flow = TruthFlow(truth["flows"], fail_at=10)
    with pytest.raises(InputError, match="frame 10 is broken"):
        segment_sequence(
            sequence,
            flow,
            None,
            MetricDepth(SPEC.focal, SPEC.depth),
            options=SessionOptions(threaded=threaded, queue_size=1),
        )


def test_session_misuse_is_a_clear_error(synthetic):
    _, truth = synthetic
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    session = SegmentationSession(TruthFlow(truth["flows"]), metric)
    with pytest.raises(InputError, match="set_target"):
        session.result()
    rgb = np.zeros((72, 96, 3), np.uint8)
    session.add_frame(Frame(0, rgb, gripper_position=np.zeros(3), action=0))
    session.add_frame(Frame(1, rgb, gripper_position=np.zeros(3), action=1))
    with pytest.raises(InputError, match="contiguous"):
        session.add_frame(Frame(2, rgb, gripper_position=np.zeros(3), action=0))
    with pytest.raises(InputError, match="queue_size"):
        SessionOptions(queue_size=0)
    session.set_target(Frame(3, rgb))
    with pytest.raises(InputError, match="already"):
        session.set_target(Frame(3, rgb))


def test_empty_sequence_of_actions_gives_no_actions():
    rgb = np.zeros((8, 8, 3), np.uint8)
    flow = TruthFlow({})
    session = SegmentationSession(flow, MetricDepth(100.0, 1.0), target=Frame(0, rgb))
    result = session.result()
    assert result.actions == [] and result.votes("mcor").shape == (8, 8)
    assert not result.votes("mcor").any()


def test_context_manager_stops_workers_on_error(synthetic):
    sequence, truth = synthetic
    frames = list(sequence)
    with pytest.raises(RuntimeError, match="robot stopped"):
        with SegmentationSession(
            TruthFlow(truth["flows"]),
            MetricDepth(SPEC.focal, SPEC.depth),
            target=frames[-1],
            options=SessionOptions(queue_size=1),
        ) as session:
            for frame in frames[:20]:
                session.add_frame(frame)
            raise RuntimeError("robot stopped")
    assert not any(t.is_alive() for t in session._threads)
    with pytest.raises(InputError, match="closed"):
        session.result()


def test_photometric_check_runs_in_every_mode(synthetic):
    """Offline threaded, offline inline and online all test the same samples (the images reach
    the correlation stage) and give the same result."""
    sequence, truth = synthetic
    metric = MetricDepth(SPEC.focal, SPEC.depth)
    cfg = SegmentationConfig(photometric_max=30.0)
    flows = [f.copy() for f in truth["flows"]]
    for samples in split_actions(sequence, 0.001):
        for k in samples.indices[1::2]:  # wrong flow on the static cable in every other sample
            flows[k][truth["static"]] += 3.0
    threaded = segment_sequence(sequence, TruthFlow(flows), cfg, metric)
    inline = segment_sequence(
        sequence, TruthFlow(flows), cfg, metric, options=SessionOptions(threaded=False)
    )
    session = SegmentationSession(TruthFlow(flows), metric, cfg)
    for frame in list(sequence)[:-1]:
        session.add_frame(frame)
    session.set_target(sequence.target_frame())
    online = session.result()
    for other in (inline, online):
        assert_same(threaded.actions, other.actions)
    paper = segment_sequence(sequence, TruthFlow(flows), None, metric)
    for checked, unchecked in zip(threaded.actions, paper.actions, strict=True):
        assert checked.valid_count is not None and unchecked.valid_count is None
        # Most wrong samples on the striped static cable fail the check and are dropped.
        assert np.nanmean(checked.valid_count[truth["static"]]) < 0.8 * checked.n_samples
        assert (unchecked.flow_std[truth["static"]] > 0.002).mean() > 0.9
        assert (checked.flow_std[truth["static"]] > 0.002).mean() < 0.5

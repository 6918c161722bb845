"""``cablekit replay`` and cablekit.interactive.replay: frames at their recorded times.

The library runs on the synthetic sequence of tests/test_online.py with its exact
flows and a simulated clock (nothing sleeps); the command on the tiny simulated
sequence, as a folder and as the bag export-bag writes of it.
"""

from __future__ import annotations

import json
import threading
from pathlib import Path

import pytest
from synthetic import synthetic_frames
from test_online import CHECKS, SPEC, ExactFlow, same_images, with_arm_masks
from tiny_sim import tiny_sequence_dir

from cablekit.cli import main
from cablekit.errors import FormatError, InputError
from cablekit.interactive import (
    MetricDepth,
    ReplayConfig,
    replay_sequence,
    segment_sequence_online,
)
from cablekit.replay import recorded_times, source_kind
from cablekit.sequence import in_memory_sequence, split_actions

METRIC = MetricDepth(SPEC.focal, SPEC.depth)


class FakeClock:
    """Simulated time: :meth:`wait_until` jumps there at once; ``on_wait`` sees each wait."""

    def __init__(self, on_wait=None) -> None:
        self.t = 0.0
        self.waits: list[float] = []
        self.on_wait = on_wait

    def now(self) -> float:
        return self.t

    def wait_until(self, t: float) -> None:
        self.waits.append(t)
        self.t = max(self.t, t)
        if self.on_wait is not None:
            self.on_wait(self.t)


class GatedMetric(MetricDepth):
    """Eq. 3's scale, held until ``gate`` opens: stage 1 stops at its first frame."""

    def scale(self, depth):
        assert GATE.wait(30), "the gate never opened"
        return super().scale(depth)


GATE = threading.Event()


@pytest.fixture(scope="module")
def synthetic():
    frames, truth, metadata = synthetic_frames(SPEC)
    frames = with_arm_masks(frames)
    return in_memory_sequence("synthetic", frames, metadata), frames, truth


def _kept(sequence) -> list[list[int]]:
    return [s.indices.tolist() for s in split_actions(sequence, CHECKS.delta_g)]


@pytest.mark.parametrize("realtime", [False, True])
def test_replay_gives_the_online_result(synthetic, realtime):
    sequence, frames, truth = synthetic
    online = segment_sequence_online(sequence, ExactFlow(frames, truth["flows"]), CHECKS, METRIC)
    clock = FakeClock()
    config = ReplayConfig(realtime=realtime, clock=clock)
    report = replay_sequence(sequence, ExactFlow(frames, truth["flows"]), CHECKS, METRIC, config)
    same_images(report.result.actions, online.actions)
    kept = _kept(sequence)
    assert [d.index for d in report.deliveries] == kept[0] + kept[1]
    assert [len(a.frames_behind) for a in report.actions] == [len(k) for k in kept]
    assert report.result.online["target_flows"] == 2
    assert report.target.index == len(sequence) - 1
    assert (clock.waits != []) is realtime  # as fast as possible: no waiting at all


def test_realtime_deliveries_follow_the_recorded_times(synthetic):
    sequence, frames, truth = synthetic
    n = len(sequence)
    times = tuple(100.0 + 0.05 * k + (0.5 if k > n // 2 else 0.0) for k in range(n))
    clock = FakeClock()
    config = ReplayConfig(realtime=True, times_s=times, speed=2.0, threaded=False, clock=clock)
    report = replay_sequence(sequence, ExactFlow(frames, truth["flows"]), CHECKS, METRIC, config)
    first = report.deliveries[0].index
    expected = [(times[d.index] - times[first]) / 2.0 for d in report.deliveries]
    assert [d.scheduled_s for d in report.deliveries] == pytest.approx(expected, abs=1e-12)
    assert [d.delivered_s for d in report.deliveries] == [d.scheduled_s for d in report.deliveries]
    assert report.target.delivered_s == pytest.approx((times[-1] - times[first]) / 2.0)
    assert all(d.late_s == 0 for d in report.deliveries)
    # one stage in the caller's thread: never a frame behind, every action kept up
    assert [a.frames_behind for a in report.actions] == [[0] * len(k) for k in _kept(sequence)]
    assert report.kept_up() is True
    assert report.camera_interval_s == pytest.approx(0.025)
    assert [a.kept_interval_s for a in report.actions] == pytest.approx([0.025, 0.025])
    block = report.to_dict()
    assert block["actions"][0]["frames_behind"] == [0] * len(_kept(sequence)[0])
    assert block["latency"]["target_flows"] == 2 and block["kept_up"] is True


def test_frames_behind_count_what_stage_one_has_not_handed_on(synthetic):
    """Stage 1 held at its first frame until the target's time: each frame finds every
    earlier one waiting, and each action ends with all frames so far behind."""
    sequence, frames, truth = synthetic
    target_time = (len(sequence) - 1 - _kept(sequence)[0][0]) / 15.0
    at_target: list[float] = []

    def on_wait(t: float) -> None:  # the last action's end is probed at the target's time
        at_target.extend([t] if t >= target_time - 1e-9 else [])
        if len(at_target) == 2:  # the target's own wait: let stage 1 go
            GATE.set()

    GATE.clear()
    clock = FakeClock(on_wait=on_wait)
    metric = GatedMetric(SPEC.focal, SPEC.depth)
    config = ReplayConfig(realtime=True, queue_size=1000, clock=clock)
    report = replay_sequence(sequence, ExactFlow(frames, truth["flows"]), CHECKS, metric, config)
    n0, n1 = (len(k) for k in _kept(sequence))
    assert report.actions[0].frames_behind == list(range(n0))
    assert report.actions[1].frames_behind == list(range(n0, n0 + n1))
    assert [a.behind_at_end for a in report.actions] == [n0, n0 + n1]
    assert [a.kept_up for a in report.actions] == [False, False]
    assert 0 <= report.target.behind <= n0 + n1
    online = segment_sequence_online(sequence, ExactFlow(frames, truth["flows"]), CHECKS, METRIC)
    same_images(report.result.actions, online.actions)  # a late stage 1 changes no pixel


def test_replay_config_refuses_bad_settings(synthetic):
    sequence, frames, truth = synthetic
    for bad in ({"speed": 0.0}, {"speed": float("nan")}, {"frame_rate": -1.0}):
        with pytest.raises(InputError):
            ReplayConfig(**bad)
    with pytest.raises(InputError, match="non-decreasing"):
        ReplayConfig(times_s=(0.0, 1.0, 0.5))
    with pytest.raises(InputError, match="queue_size"):
        ReplayConfig(queue_size=0)
    config = ReplayConfig(times_s=(0.0, 1.0))
    with pytest.raises(InputError, match=f"expected {len(sequence)} recorded times"):
        replay_sequence(sequence, ExactFlow(frames, truth["flows"]), CHECKS, METRIC, config)


# --- the command ------------------------------------------------------------------------


def _masks(folder: Path) -> list[bytes]:
    doc = json.loads((folder / "result.json").read_text())
    return [(folder / a["mask"]).read_bytes() for a in doc["actions"]]


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    seq = tiny_sequence_dir(tmp_path_factory)
    out = tmp_path_factory.mktemp("replay_tiny")
    assert main(["segment", str(seq), "--out", str(out / "online"), "--online"]) == 0
    return seq, out


def test_replay_command_writes_segment_online_masks_and_a_replay_block(tiny, tmp_path, capsys):
    seq, out = tiny
    assert main(["replay", str(seq), "--out", str(tmp_path / "fast")]) == 0
    argv = ["replay", str(seq), "--out", str(tmp_path / "rt"), "--realtime", "--speed", "20"]
    assert main([*argv, "--sequential"]) == 0
    printed = capsys.readouterr().out
    assert "| action | frames |" in printed and "| target image -> result |" in printed
    reference = _masks(out / "online")
    assert _masks(tmp_path / "fast") == reference and _masks(tmp_path / "rt") == reference
    doc = json.loads((tmp_path / "rt" / "result.json").read_text())
    block = doc["replay"]
    kept = [a["n_samples"] for a in doc["actions"]]
    assert block["kind"] == "sequence" and block["times"] == "15 frames/s"
    assert block["realtime"] is True and block["speed"] == 20.0 and block["kept_up"] is True
    assert [a["frames_behind"] for a in block["actions"]] == [[0] * k for k in kept]
    assert [a["frames_behind_at_end"] for a in block["actions"]] == [0, 0]
    assert block["camera_interval_s"] == pytest.approx(1 / 300)
    assert block["target"]["index"] == doc["target_index"] == 67
    assert block["latency"]["target_flows"] == 2 and block["latency"]["result_s"] > 0
    assert doc["extra"]["online"]["enabled"] is True
    fast = json.loads((tmp_path / "fast" / "result.json").read_text())["replay"]
    assert fast["realtime"] is False and fast["kept_up"] is None
    assert all(isinstance(b, int) for a in fast["actions"] for b in a["frames_behind"])


def test_a_bag_round_trip_replays_to_the_same_masks(tiny, tmp_path, capsys):
    seq, out = tiny
    bag = tmp_path / "tiny.mcap"
    assert main(["export-bag", str(seq), "--out", str(bag)]) == 0
    assert source_kind(bag) == "bag" and source_kind(seq) == "sequence"
    result = tmp_path / "from_bag"
    assert main(["replay", str(bag), "--out", str(result), "--realtime", "--speed", "10"]) == 0
    assert _masks(result) == _masks(out / "online")
    doc = json.loads((result / "result.json").read_text())
    assert doc["sequence"] == "tiny" and doc["extra"]["sequence_dir"] == str(bag)
    block = doc["replay"]
    assert block["kind"] == "bag" and block["times"] == "recorded stamps"
    assert block["camera_interval_s"] == pytest.approx(1 / 300)  # export-bag's 30 frames/s
    assert sorted(p.name for p in tmp_path.iterdir()) == ["from_bag", "tiny.mcap"]  # no temporary


def test_an_imported_sequence_is_replayed_at_its_stamps(tmp_path):
    (tmp_path / "import_report.json").write_text(
        json.dumps({"stamps_ns": [5, 1_000_005, 3_000_005]})
    )
    assert recorded_times(tmp_path) == (0.0, 0.001, 0.003)
    (tmp_path / "import_report.json").write_text(json.dumps({"stamps_ns": [5, 1]}))
    with pytest.raises(FormatError, match="back in time"):
        recorded_times(tmp_path)
    assert recorded_times(tmp_path / "none") is None


def _run(argv: list[str], capsys) -> tuple[int, list[str]]:
    code = main(argv)
    return code, capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--flow", "oracle"], "oracle"),
        (["--speed", "0"], "--speed"),
        (["--speed", "inf"], "--speed"),
        (["--frame-rate", "nan"], "--frame-rate"),
        (["--color", "/camera/color"], "--color: applies to a bag"),
        (["--threads", "100000"], "--threads"),
    ],
)
def test_bad_options_are_one_line_and_exit_2(tiny, tmp_path, capsys, extra, message):
    seq, _ = tiny
    code, err = _run(["replay", str(seq), "--out", str(tmp_path / "o"), *extra], capsys)
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert not (tmp_path / "o").exists()


def test_bad_inputs_are_one_line_and_exit_2(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("not a bag")
    (tmp_path / "empty").mkdir()
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "mine.txt").write_text("keep")
    for source, message in (
        (tmp_path / "missing", "does not exist"),
        (tmp_path / "notes.txt", "not a bag"),
        (tmp_path / "empty", "empty"),
    ):
        code, err = _run(["replay", str(source), "--out", str(tmp_path / "o")], capsys)
        assert code == 2 and len(err) == 1 and message in err[0] and str(source) in err[0], err
    code, err = _run(["replay", str(tmp_path / "empty"), "--out", str(tmp_path / "user")], capsys)
    assert code == 2 and "refusing to replace it" in err[0]
    assert (tmp_path / "user" / "mine.txt").read_text() == "keep"
    with pytest.raises(SystemExit) as exc:
        main(["replay", str(tmp_path / "empty")])  # no --out: argparse's own error
    assert exc.value.code == 2

"""Replay a recorded sequence into the online session at its recorded times.

:func:`replay_sequence` feeds the kept frames of the delta_g plan to an
:class:`~cablekit.interactive.online.OnlineSegmentationSession` in the online
order (as :func:`~cablekit.interactive.online.segment_sequence_online` does),
then the target image, and reports whether stage 1 kept up with the motion and
how long the result took after the target.

* ``realtime``: each frame is given at its recorded time (seconds since the
  first kept frame's, divided by ``speed``); a frame is read before its time
  comes, so reading is not counted, and the target is given at its own time
  whatever stage 1 still has to do (the latency then includes any backlog).
* otherwise: as fast as the session takes them, and the target once both
  stages have caught up, exactly as ``cablekit segment --online``.

Frames behind: at each delivery, the frames given before that stage 1 has not
yet handed on (its queue and the frame it is flowing). At an action's end,
the same count one camera interval after the action's last image (the next
image's recorded time): zero when stage 1 kept up with that action. The clock
is injectable (:class:`Clock`), so a test replays in simulated time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from cablekit.errors import InputError
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.depth import MetricDepth, metric_depth_for
from cablekit.interactive.online import OnlineSegmentationSession
from cablekit.interactive.pipeline import SessionOptions
from cablekit.interactive.result import SegmentationResult
from cablekit.sequence import ActionSamples, Sequence, split_actions

#: Frames per second of a sequence without recorded times: the CMCor camera and the simulator.
DEFAULT_FRAME_RATE = 15.0
#: Largest ``speed`` (replay that many times faster than recorded).
MAX_SPEED = 1000.0
#: Queue between the stages with ``realtime``: deep enough that a slow stage 1 shows as
#: frames behind rather than holding the deliveries back (each waiting frame is one image).
REALTIME_QUEUE_SIZE = 64


class Clock(Protocol):
    """Where the replay reads the time and waits (seconds, any origin)."""

    def now(self) -> float:
        """The current time, seconds."""
        ...

    def wait_until(self, t: float) -> None:
        """Return once :meth:`now` is at least ``t`` (at once when it already is)."""
        ...


class MonotonicClock:
    """The real clock: :func:`time.perf_counter`, waiting with :func:`time.sleep`."""

    def now(self) -> float:
        return time.perf_counter()

    def wait_until(self, t: float) -> None:
        while (left := t - time.perf_counter()) > 0:
            time.sleep(min(left, 0.25))


@dataclass(frozen=True)
class ReplayConfig:
    """How frames are delivered.

    Parameters
    ----------
    realtime : bool
        Give each frame at its recorded time (module docstring); else as fast as possible.
    times_s : tuple of float, optional
        Recorded time of every image of the sequence, seconds (any origin, non-decreasing);
        None: ``1 / frame_rate`` apart.
    frame_rate : float
        Frames per second when ``times_s`` is None.
    speed : float
        Recorded time is divided by this (2: twice as fast as recorded).
    queue_size : int, optional
        Capacity of each queue between the stages; None: :data:`REALTIME_QUEUE_SIZE` with
        ``realtime``, else the session's default (4).
    threaded : bool
        Flow and correlation in their own threads (False: inline, so never behind).
    clock : Clock
        The time source (default the real clock).
    """

    realtime: bool = False
    times_s: tuple[float, ...] | None = None
    frame_rate: float = DEFAULT_FRAME_RATE
    speed: float = 1.0
    queue_size: int | None = None
    threaded: bool = True
    clock: Clock = field(default_factory=MonotonicClock, compare=False, repr=False)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.frame_rate) and 0 < self.frame_rate <= 10_000):
            raise InputError(f"frame_rate: expected 0..10000 frames/s, got {self.frame_rate!r}")
        if not (math.isfinite(self.speed) and 0 < self.speed <= MAX_SPEED):
            raise InputError(f"speed: expected a factor in (0, {MAX_SPEED:g}], got {self.speed!r}")
        if self.queue_size is not None:
            SessionOptions(queue_size=self.queue_size)  # the session's own check
        if self.times_s is not None:
            t = np.asarray(self.times_s, dtype=np.float64)
            if t.ndim != 1 or not np.all(np.isfinite(t)) or np.any(np.diff(t) < 0):
                raise InputError("times_s: expected finite, non-decreasing seconds")

    def image_times(self, n: int) -> np.ndarray:
        """``(n,)`` recorded time of each image, seconds, from the first image's."""
        if self.times_s is None:
            return np.arange(n, dtype=np.float64) / self.frame_rate
        t = np.asarray(self.times_s, dtype=np.float64)
        if len(t) != n:
            raise InputError(f"times_s: expected {n} recorded times, one per image, got {len(t)}")
        return t - t[0]


@dataclass(frozen=True)
class Delivery:
    """One frame given to the session.

    ``scheduled_s`` its recorded time since the first kept frame's (divided by the
    speed), ``delivered_s`` the clock's time since the replay started when it was given
    (s); ``behind`` the frames given before that stage 1 had not handed on.
    """

    index: int
    action: int
    scheduled_s: float
    delivered_s: float
    behind: int

    @property
    def late_s(self) -> float:
        """How much later than its recorded time the frame was given, s (0 when on time)."""
        return max(0.0, self.delivered_s - self.scheduled_s)


@dataclass
class ActionReplay:
    """Whether stage 1 kept up during one action.

    Attributes
    ----------
    action : int
    frames_behind : list of int
        :attr:`Delivery.behind` of each kept frame of the action, in order.
    behind_at_end : int
        Frames not yet handed on by stage 1 one camera interval after the action's last image.
    kept_interval_s : float
        Median recorded interval between the action's kept frames, s (speed applied).
    stage1_s_per_frame : float
        Stage 1's time per flowed frame of the action (the reference is not flowed), s.
    late_s : float
        Largest lateness of its deliveries, s.
    """

    action: int
    frames_behind: list[int]
    behind_at_end: int
    kept_interval_s: float
    stage1_s_per_frame: float
    late_s: float

    @property
    def kept_up(self) -> bool:
        """Nothing of the action was still waiting for stage 1 at its end."""
        return self.behind_at_end == 0

    def to_dict(self, timed: bool = True) -> dict:
        """The action's entry of the ``replay`` block (``kept_up`` None unless ``timed``)."""
        return {
            "action": self.action,
            "frames": len(self.frames_behind),
            "frames_behind": list(self.frames_behind),
            "max_frames_behind": max(self.frames_behind, default=0),
            "frames_behind_at_end": self.behind_at_end,
            "kept_up": self.kept_up if timed else None,
            "kept_interval_s": self.kept_interval_s,
            "stage1_s_per_frame": self.stage1_s_per_frame,
            "max_late_s": self.late_s,
        }


@dataclass
class ReplayReport:
    """What :func:`replay_sequence` measured, beside its result.

    Attributes
    ----------
    result : SegmentationResult
        As :func:`~cablekit.interactive.online.segment_sequence_online` gives it.
    realtime : bool
    speed : float
    camera_interval_s : float
        Median recorded interval between consecutive images, s (speed applied).
    deliveries : list of Delivery
        Every kept frame, in the order given.
    actions : list of ActionReplay
    target : Delivery
        The target image (``action`` -1).
    """

    result: SegmentationResult
    realtime: bool
    speed: float
    camera_interval_s: float
    deliveries: list[Delivery]
    actions: list[ActionReplay]
    target: Delivery

    def latency(self) -> dict[str, float | int]:
        """The latency after the target image and its parts, s (the prior once it is known).

        ``result_s`` counts from when the target was given; ``target_late_s`` is how much
        later than its recorded time that was (a full queue held the deliveries back), so
        ``from_recorded_s`` is the latency from the target's recorded time, prior included.
        """
        online = self.result.online or {}
        prior = float(online.get("prior_s", 0.0))
        latency = float(self.result.timings.latency)
        late = self.target.late_s if self.realtime else 0.0
        return {
            "result_s": latency,
            "target_flows": int(online.get("target_flows", 0)),
            "target_flow_s": float(online.get("target_flow_s", 0.0)),
            "mapping_s": float(online.get("mapping_s", 0.0)),
            "caught_up_s": float(online.get("caught_up_s", 0.0)),
            "prior_s": prior,
            "with_prior_s": latency + prior,
            "target_late_s": late,
            "from_recorded_s": late + latency + prior,
        }

    def kept_up(self) -> bool | None:
        """Stage 1 kept up with every action; None unless frames came at their times."""
        return all(a.kept_up for a in self.actions) if self.realtime else None

    def to_dict(self) -> dict:
        """The ``replay`` block of ``result.json`` (``kept_up`` null unless ``realtime``)."""
        return {
            "realtime": self.realtime,
            "speed": self.speed,
            "camera_interval_s": self.camera_interval_s,
            "frames": len(self.deliveries),
            "kept_up": self.kept_up(),
            "actions": [a.to_dict(self.realtime) for a in self.actions],
            "target": {
                "index": self.target.index,
                "scheduled_s": self.target.scheduled_s,
                "delivered_s": self.target.delivered_s,
                "frames_behind": self.target.behind,
            },
            "latency": self.latency(),
        }


class _Feeder:
    """Gives the frames of one replay at their times and records what happened.

    The session is made on the first frame (its arm masks decide the config's
    ``use_arm_masks``, as :func:`~cablekit.interactive.online.segment_sequence_online`
    does); ``times`` are the recorded times of every image, s since the first kept one.
    """

    def __init__(self, sequence, flow, config, metric, replay: ReplayConfig, plan) -> None:
        self.sequence, self.flow, self.config, self.metric = sequence, flow, config, metric
        self.replay, self.plan = replay, plan
        times = replay.image_times(len(sequence)) / replay.speed
        kept = [int(i) for samples in plan for i in samples.indices.tolist()]
        self.times = times - times[kept[0] if kept else sequence.target_index]
        self.session: OnlineSegmentationSession | None = None
        self.start = 0.0
        self.given = 0
        self.read = 0.0
        self.deliveries: list[Delivery] = []
        self.ends: dict[int, int] = {}

    def frame(self, index: int):
        """Read image ``index`` (before its time comes), counting the time taken."""
        t0 = time.perf_counter()
        frame = self.sequence[index]
        self.read += time.perf_counter() - t0
        return frame

    def open(self, frame) -> OnlineSegmentationSession:
        """The session, made for ``frame`` (the first kept one, or None without any)."""
        if self.session is None:
            has_arm = frame.arm_mask is not None if frame is not None else None
            has_arm = self.config.use_arm_masks is True if has_arm is None else has_arm
            cfg = self.config.resolve_arm_masks(has_arm, self.sequence.metadata.poor_arm_masks)
            realtime = REALTIME_QUEUE_SIZE if self.replay.realtime else None
            size = self.replay.queue_size or realtime
            options = SessionOptions(self.replay.threaded, **({"queue_size": size} if size else {}))
            self.session = OnlineSegmentationSession(
                self.flow, self.metric, cfg, plan=self.plan, options=options
            )
            self.start = self.replay.clock.now()
        return self.session

    def behind(self) -> int:
        """Frames given so far that stage 1 has not handed on."""
        progress = list(self.session.stage1_progress.values()) if self.session else []
        return max(0, self.given - sum(p.frames for p in progress))

    def wait_for(self, index: int) -> float:
        """With ``realtime``, wait until image ``index``'s time; returns that time (s)."""
        scheduled = float(self.times[index])
        if self.replay.realtime:
            self.replay.clock.wait_until(self.start + scheduled)
        return scheduled

    def deliver(self, index: int, action: int) -> Delivery:
        """Wait for image ``index``'s time; the delivery about to be made (not yet recorded)."""
        scheduled = self.wait_for(index)
        return Delivery(
            index, action, scheduled, self.replay.clock.now() - self.start, self.behind()
        )

    def give(self, index: int, action: int) -> None:
        frame = self.frame(index)
        session = self.open(frame)
        delivery = self.deliver(index, action)
        session.add_frame(frame)
        self.given += 1
        self.deliveries.append(delivery)

    def end_action(self, samples: ActionSamples) -> None:
        """Frames behind one camera interval after the action's last image."""
        last = int(self.sequence.action_indices(int(samples.action))[-1])
        self.wait_for(min(last + 1, self.sequence.target_index))
        self.ends[int(samples.action)] = self.behind()

    def give_target(self) -> tuple[SegmentationResult, Delivery]:
        """The target: at its time (``realtime``) or once both stages caught up."""
        target = self.frame(self.sequence.target_index)
        session = self.open(None)
        caught_up = 0.0 if self.replay.realtime else session.wait_caught_up()
        delivery = self.deliver(int(target.index), -1)
        session.set_target(target)
        result = session.result(self.sequence.name)
        session.online_timings.caught_up = caught_up
        result.timings.read = self.read
        result.online = session.online_timings.to_dict()
        return result, delivery

    def action_replay(self, samples: ActionSamples) -> ActionReplay:
        """One action's figures from its deliveries and stage 1's record."""
        action = int(samples.action)
        mine = [d for d in self.deliveries if d.action == action]
        progress = self.session.stage1_progress.get(action) if self.session else None
        flowed = max((progress.frames if progress else 0) - 1, 1)  # the reference is not flowed
        gaps = np.diff(self.times[np.asarray(samples.indices, dtype=np.int64)])
        return ActionReplay(
            action=action,
            frames_behind=[d.behind for d in mine],
            behind_at_end=self.ends.get(action, 0),
            kept_interval_s=float(np.median(gaps)) if gaps.size else 0.0,
            stage1_s_per_frame=(progress.seconds / flowed) if progress else 0.0,
            late_s=max((d.late_s for d in mine), default=0.0),
        )


def replay_sequence(
    sequence: Sequence,
    flow: Callable,
    config: SegmentationConfig | None = None,
    metric: MetricDepth | None = None,
    replay: ReplayConfig | None = None,
    progress: Callable[[int], None] | None = None,
) -> ReplayReport:
    """Feed a sequence's kept frames to the online session at their recorded times.

    Parameters
    ----------
    sequence : Sequence
    flow : FlowEstimator
        A computed flow (the oracle is refused online).
    config : SegmentationConfig, optional
    metric : MetricDepth, optional
        Default: gripper depth and focal length from the sequence metadata.
    replay : ReplayConfig, optional
        Default: as fast as possible, the real clock.
    progress : callable, optional
        Called with the number of frames given so far after each.

    Returns
    -------
    ReplayReport; its ``result`` is the online result in the target frame, with
    ``online`` set, and equals :func:`~cablekit.interactive.online.segment_sequence_online`'s.

    Examples
    --------
    >>> from cablekit.sequence import Frame, in_memory_sequence
    >>> zero_flow = lambda a, b, index=None: np.zeros((8, 8, 2), np.float32)
    >>> frames = [Frame(k, np.zeros((8, 8, 3), np.uint8), action=0 if k < 5 else -1,
    ...                 gripper_position=np.array([0.002 * min(k, 4), 0, 0])) for k in range(6)]
    >>> report = replay_sequence(in_memory_sequence("s", frames), zero_flow,
    ...                          metric=MetricDepth(500.0, 1.0),
    ...                          replay=ReplayConfig(realtime=True, speed=100.0, threaded=False))
    >>> [round(d.scheduled_s, 4) for d in report.deliveries], round(report.target.scheduled_s, 4)
    ([0.0, 0.0007, 0.0013, 0.002, 0.0027], 0.0033)
    >>> report.actions[0].frames_behind, report.result.actions[0].n_samples
    ([0, 0, 0, 0, 0], 5)
    """
    cfg = config if config is not None else SegmentationConfig()
    metric = metric if metric is not None else metric_depth_for(sequence)
    replay = replay if replay is not None else ReplayConfig()
    plan = split_actions(sequence, cfg.delta_g)
    feeder = _Feeder(sequence, flow, cfg, metric, replay, plan)
    try:
        for samples in plan:
            for index in samples.indices.tolist():
                feeder.give(int(index), int(samples.action))
                if progress is not None:
                    progress(feeder.given)
            if len(samples):
                feeder.end_action(samples)
        result, target = feeder.give_target()
    except BaseException:
        if feeder.session is not None:
            feeder.session.close()
        raise
    gaps = np.diff(feeder.times)
    return ReplayReport(
        result=result,
        realtime=replay.realtime,
        speed=replay.speed,
        camera_interval_s=float(np.median(gaps)) if gaps.size else 0.0,
        deliveries=feeder.deliveries,
        actions=[feeder.action_replay(s) for s in plan if len(s)],
        target=target,
    )

"""The two-stage streaming pipeline of MSeg / MCor (MCor paper, Sec. IV and Table VI).

Stage 1 computes the optical flow from the target image to a frame; stage 2
adds it to the action's moments (:class:`~cablekit.interactive.accumulator.ActionAccumulator`).
The stages run in two worker threads joined by bounded queues, so the flow of
frame k+1 is computed while frame k is correlated (OpenCV and numpy release
the GIL); the caller's thread only reads frames and calls :meth:`add_frame`.

Two ways to feed a :class:`SegmentationSession`:

(a) offline, the target known first (:func:`segment_sequence` does this for a
    whole sequence): the target image is read first, the delta_g sub-sampling
    plan is computed from the gripper positions (:func:`~cablekit.sequence.split_actions`)
    and only the kept frames stream through both stages as they are read;
(b) online beside a robot: frames arrive before the target. A frame is kept
    only when the gripper moved at least ``delta_g`` since the last kept frame
    of its action (along the action direction when it is known, in 3D at half
    that step otherwise, re-sub-sampled along the estimated direction when the
    action ends); kept frames wait in the session until the target arrives
    (:meth:`SegmentationSession.set_target`) -- and, without a known direction,
    until their action ends -- then stream through both stages. The memory
    held is then that of the kept frames only, about
    ``N_kept x H x W x 3`` bytes (plus depth in ``pixel`` mode): with
    delta_g = 1 mm and a +-2 cm action repeated 3 times, ~240 frames per
    action, ~660 MB at 1280 x 720 (use a crop or a smaller image to reduce
    it). With the target known (a), memory is independent of the sequence
    length: the queues hold at most ``queue_size`` frames and flows each;
(c) online against a reference (:class:`~cablekit.interactive.online.OnlineSegmentationSession`,
    ``segment_sequence(..., online=True)``): each kept frame is flowed as it
    arrives against its action's first kept image, and the target only adds one
    flow per action (:mod:`cablekit.interactive.online`).

Arm masks: with ``config.use_arm_masks`` True (or None, "auto", in a session:
whenever a frame carries ``arm_mask``), stage 1 also dilates the frame's arm
mask (:func:`~cablekit.interactive.accumulator.arm_invalid_mask`) and stage 2
excludes the sample at the covered pixels. :func:`segment_sequence` resolves
"auto" from the sequence (its first kept frame has an arm mask and the
metadata does not flag ``poor_arm_masks``).

Photometric check: with ``config.photometric_max`` set, stage 2 also tests each
moving sample's flow against the colours of the target and of image k
(:mod:`cablekit.interactive.photometric`); the stage 1 hand-over then carries
the frame's image as well (a reference, not a copy).

Forward-backward check: with ``config.fb_max`` set, stage 1 also computes the
flow from image k back to the target and stage 2 excludes moving samples that
do not return (:mod:`cablekit.interactive.consistency`): twice the flow.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from cablekit.errors import CablekitError, InputError
from cablekit.interactive.accumulator import ActionAccumulator, arm_invalid_mask
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.depth import MetricDepth, metric_depth_for
from cablekit.interactive.result import ActionResult, SegmentationResult, StageTimings
from cablekit.sequence import (
    ActionSamples,
    Frame,
    Sequence,
    action_direction,
    gripper_displacement,
    split_actions,
    subsample_by_displacement,
)


@dataclass(frozen=True)
class SessionOptions:
    """Run-time options of a :class:`SegmentationSession`.

    Parameters
    ----------
    threaded : bool
        Run flow and correlation in two worker threads (True) or inline in
        :meth:`SegmentationSession.add_frame` (False: simpler to debug).
    queue_size : int
        Capacity of each queue between the stages; ``add_frame`` blocks when
        the flow stage is that far behind.
    buffer_step : float
        Online mode without a known action direction: frames are buffered when
        the gripper moved ``buffer_step * delta_g`` (3D) since the last
        buffered one; the final sub-sampling along the estimated direction
        then keeps a subset.
    """

    threaded: bool = True
    queue_size: int = 4
    buffer_step: float = 0.5

    def __post_init__(self) -> None:
        if int(self.queue_size) < 1:
            raise InputError(f"queue_size: expected at least 1, got {self.queue_size}")
        if not 0 < self.buffer_step <= 1:
            raise InputError(f"buffer_step: expected a value in (0, 1], got {self.buffer_step}")


@dataclass
class _Sample:
    """A kept frame waiting for or travelling through the stages."""

    frame: Frame
    action: int
    d_g: float


@dataclass
class _FlowSample:
    """A sample after stage 1: its flow, Eq. 3 scale and invalid pixels (or None)."""

    action: int
    d_g: float
    flow: np.ndarray
    scale: object
    index: int
    invalid: np.ndarray | None = None
    image: np.ndarray | None = None
    backward: np.ndarray | None = None


@dataclass
class _OnlineAction:
    """Online bookkeeping of one action before its direction is known."""

    action: int
    direction: np.ndarray | None
    origin: np.ndarray
    positions: list[np.ndarray]
    buffered: list[Frame]
    last_kept: np.ndarray
    last_d: float = 0.0


_DONE = object()


class SegmentationSession:
    """Stream frames through flow and correlation; ask for the result after the target.

    Parameters
    ----------
    flow : FlowEstimator
        ``flow(target, image, index=...) -> (H, W, 2)`` (see :mod:`cablekit.flow`).
    metric : MetricDepth
        Eq. 3 depth and focal length.
    config : SegmentationConfig, optional
        Thresholds (defaults: Table II and the beta = 0.4 row of Table III).
        ``use_arm_masks`` True or None: a frame's ``arm_mask`` (when it has
        one) excludes the sample where the dilated mask covers a pixel;
        False ignores arm masks (the paper's formulation).
    target : Frame, optional
        The target image when known first (offline); otherwise call
        :meth:`set_target` when it arrives.
    plan : list of ActionSamples, optional
        The delta_g plan (:func:`~cablekit.sequence.split_actions`): only its
        frames are used, with its ``d_g``. Without a plan the session
        sub-samples as frames arrive (module docstring, mode b).
    directions : dict, optional
        Known unit action directions ``Delta_a / |Delta_a|`` (robot base
        frame) per action id, used without a plan.
    options : SessionOptions, optional

    Examples
    --------
    >>> import numpy as np
    >>> from cablekit.sequence import Frame
    >>> zero_flow = lambda target, image, index=None: np.zeros((8, 8, 2), np.float32)
    >>> s = SegmentationSession(zero_flow, MetricDepth(500.0, 1.0))
    >>> for k in range(5):
    ...     s.add_frame(Frame(k, np.zeros((8, 8, 3), np.uint8),
    ...                       gripper_position=np.array([0.002 * k, 0, 0]), action=0))
    True
    True
    True
    True
    True
    >>> s.set_target(Frame(5, np.zeros((8, 8, 3), np.uint8)))
    >>> r = s.result()
    >>> r.actions[0].n_samples, float(r.actions[0].c0[0, 0])
    (5, 0.0)
    """

    def __init__(
        self,
        flow: Callable,
        metric: MetricDepth,
        config: SegmentationConfig | None = None,
        target: Frame | None = None,
        plan: list[ActionSamples] | None = None,
        directions: dict[int, np.ndarray] | None = None,
        options: SessionOptions | None = None,
    ) -> None:
        self.flow = flow
        self.metric = metric
        self.config = config if config is not None else SegmentationConfig()
        if self.config.fb_max is not None and getattr(flow, "name", "") == "oracle":
            raise InputError("fb_max: the forward-backward check needs a computed flow, not oracle")
        self.options = options if options is not None else SessionOptions()
        self.timings = StageTimings()
        self._plan = _plan_lookup(plan) if plan is not None else None
        self._directions = {int(k): _unit(v) for k, v in (directions or {}).items()}
        self._online: dict[int, _OnlineAction] = {}
        self._ready: list[_Sample] = []
        self._target: Frame | None = None
        self._results: list[ActionResult] = []
        self._accumulator: ActionAccumulator | None = None
        self._finished: set[int] = set()
        self._error: BaseException | None = None
        self._threads: list[threading.Thread] = []
        self._flow_queue: queue.Queue = queue.Queue(self.options.queue_size)
        self._corr_queue: queue.Queue = queue.Queue(self.options.queue_size)
        self._closed = False
        self._done_sent = False
        self._started_at: float | None = None
        self._target_at: float | None = None
        if target is not None:
            self.set_target(target)

    # --- public API -------------------------------------------------------------------------

    @property
    def target(self) -> Frame | None:
        return self._target

    def set_target(self, frame: Frame) -> None:
        """Give the target image (the last one of the sequence); buffered frames start flowing."""
        self._check_target(frame)
        self._target_at = time.perf_counter()
        self._target = frame
        if self.options.threaded:
            self._start_workers()
        ready, self._ready = self._ready, []
        for sample in ready:
            self._dispatch(sample)

    def _check_target(self, frame: Frame) -> None:
        """Raise unless ``frame`` may be the target: the first one given, with an RGB image."""
        if self._target is not None:
            raise InputError("target: the session already has its target image")
        rgb = np.asarray(frame.rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise InputError(f"target image: expected (H, W, 3) RGB, got shape {rgb.shape}")

    def add_frame(self, frame: Frame) -> bool:
        """Add the next frame; returns True when it was kept (sent on or buffered).

        Frames with action -1 (approach, release, target) are ignored; give the
        target with :meth:`set_target`. Blocks while the flow stage is
        ``queue_size`` frames behind.
        """
        self._raise_if_failed()
        if self._closed:
            raise InputError("add_frame: the session's result() was already taken")
        if self._started_at is None:
            self._started_at = time.perf_counter()
        if self._plan is not None:
            planned = self._plan.get(int(frame.index))
            if planned is None:
                return False
            self._submit(_Sample(frame, planned[0], planned[1]))
            return True
        if frame.action < 0:
            return False
        return self._add_online(frame)

    def result(self, name: str = "") -> SegmentationResult:
        """Wait for both stages to finish and return every action's result.

        Raises
        ------
        InputError
            The target image was never given.
        """
        if self._target is None:
            raise InputError("target: call set_target(frame) before result()")
        if not self._closed:
            for state in list(self._online.values()):
                self._close_online(state)
            self._closed = True
            if self.options.threaded:
                self._stop_workers()
            else:
                self._finish_action()
        self._raise_if_failed()
        if self._started_at is not None:
            self.timings.wall = time.perf_counter() - self._started_at
        self.timings.latency = time.perf_counter() - self._target_at  # type: ignore[operator]
        h, w = np.asarray(self._target.rgb).shape[:2]
        return SegmentationResult(
            sequence=name,
            image_size=(w, h),
            actions=list(self._results),
            config=self.config,
            target_index=int(self._target.index),
            depth_mode=self.metric.mode,
            flow=str(getattr(self.flow, "name", type(self.flow).__name__)),
            timings=self.timings,
            target_image=np.asarray(self._target.rgb, np.uint8),
        )

    def close(self) -> None:
        """Stop the worker threads without a result (e.g. after an error); idempotent."""
        self._closed = True
        if any(t.is_alive() for t in self._threads):
            self._error = self._error or InputError("session closed before result()")
            self._stop_workers()

    def _stop_workers(self) -> None:
        """Send the end marker once and wait until both worker threads have returned."""
        if not self._done_sent:
            self._done_sent = True
            self._put(self._flow_queue, _DONE)
        for t in self._threads:
            t.join()

    def __enter__(self) -> SegmentationSession:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # --- online sub-sampling ----------------------------------------------------------------

    def _add_online(self, frame: Frame) -> bool:
        action = int(frame.action)
        g = np.asarray(frame.gripper_position, dtype=np.float64).reshape(3)
        for other in [s for s in self._online.values() if s.action != action]:
            self._close_online(other)
        state = self._online.get(action)
        if state is None:
            if action in self._finished:
                raise InputError(
                    f"action {action}: resumed after another action; actions must be contiguous"
                )
            state = _OnlineAction(action, self._directions.get(action), g, [g], [frame], g)
            self._online[action] = state
            if state.direction is not None:
                self._submit(_Sample(frame, action, 0.0))
            return True
        state.positions.append(g)
        if state.direction is not None:
            d = float((g - state.origin) @ state.direction)
            if abs(d - state.last_d) < self.config.delta_g:
                return False
            state.last_d = d
            self._submit(_Sample(frame, action, d))
            return True
        if np.linalg.norm(g - state.last_kept) < self.options.buffer_step * self.config.delta_g:
            return False
        state.last_kept = g
        state.buffered.append(frame)
        return True

    def _close_online(self, state: _OnlineAction) -> None:
        """An action ended: estimate its direction (Eq. 2), sub-sample the buffer, send it on."""
        del self._online[state.action]
        self._finished.add(state.action)
        if state.direction is not None:
            return
        direction = action_direction(np.asarray(state.positions))
        positions = np.array([f.gripper_position for f in state.buffered], dtype=np.float64)
        d = gripper_displacement(positions.reshape(-1, 3), direction)
        for k in subsample_by_displacement(d, self.config.delta_g):
            self._submit(_Sample(state.buffered[k], state.action, float(d[k])))

    # --- the two stages ---------------------------------------------------------------------

    def _submit(self, sample: _Sample) -> None:
        if self._target is None:
            self._ready.append(sample)
        else:
            self._dispatch(sample)

    def _dispatch(self, sample: _Sample) -> None:
        if self.options.threaded:
            self._put(self._flow_queue, sample)
        else:
            self._correlate(self._compute_flow(sample))

    def _compute_flow(self, sample: _Sample) -> _FlowSample:
        """Stage 1: flow from the target to the sample's image, its Eq. 3 scale and, with arm
        masks, the pixels where the sample is invalid."""
        t0 = time.perf_counter()
        assert self._target is not None
        frame = sample.frame
        flow = self.flow(self._target.rgb, frame.rgb, index=int(frame.index))
        scale = self.metric.scale(frame.depth)
        invalid = None
        if self.config.use_arm_masks is not False and frame.arm_mask is not None:
            cfg = self.config
            invalid = arm_invalid_mask(
                frame.arm_mask, cfg.arm_margin, flow if cfg.arm_follow_flow else None
            )
        backward = None
        if self.config.fb_max is not None:
            backward = self.flow(frame.rgb, self._target.rgb)
        self.timings.flow += time.perf_counter() - t0
        image = frame.rgb if self.config.photometric_max is not None else None
        return _FlowSample(
            sample.action, sample.d_g, flow, scale, int(frame.index), invalid, image, backward
        )

    def _correlate(self, item: _FlowSample) -> None:
        """Stage 2: add one flow to its action's moments (a new action closes the previous)."""
        t0 = time.perf_counter()
        acc = self._accumulator
        action = item.action
        if acc is None or acc.action != action:
            if action in {r.action for r in self._results}:
                raise InputError(f"action {action}: its frames must arrive contiguously")
            self._finish_action()
            acc = self._accumulator = self._new_accumulator(item)
        acc.add(
            item.flow,
            item.d_g,
            item.scale,  # type: ignore[arg-type]
            item.index,
            item.invalid,
            item.image,
            item.backward,
        )
        self.timings.correlation += time.perf_counter() - t0
        self.timings.frames += 1

    def _new_accumulator(self, item: _FlowSample) -> ActionAccumulator:
        """The moments of a new action, whose first sample is ``item`` (target frame)."""
        target = self._target.rgb  # type: ignore[union-attr]
        return ActionAccumulator(item.action, item.flow.shape[:2], self.config, target)

    def _finish_action(self) -> None:
        if self._accumulator is not None:
            t0 = time.perf_counter()
            self._results.append(self._accumulator.result())
            self._accumulator = None
            self.timings.correlation += time.perf_counter() - t0

    def _start_workers(self) -> None:
        self._threads = [
            threading.Thread(target=self._flow_worker, name="cablekit-flow", daemon=True),
            threading.Thread(target=self._correlation_worker, name="cablekit-mcor", daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _flow_worker(self) -> None:
        while True:
            item = self._flow_queue.get()
            if item is _DONE:
                self._put(self._corr_queue, _DONE)
                return
            if self._error is not None:
                continue
            try:
                self._put(self._corr_queue, self._compute_flow(item))
            except BaseException as exc:  # handed to the caller's thread
                self._error = self._error or exc

    def _correlation_worker(self) -> None:
        while True:
            item = self._corr_queue.get()
            if item is _DONE:
                if self._error is None:
                    try:
                        self._finish_action()
                    except BaseException as exc:
                        self._error = exc
                return
            if self._error is not None:
                continue
            try:
                self._correlate(item)
            except BaseException as exc:
                self._error = self._error or exc

    def _put(self, q: queue.Queue, item: object) -> None:
        """Put into a bounded queue; give up when a stage failed (its consumer may be gone)."""
        while True:
            try:
                q.put(item, timeout=0.05)
                return
            except queue.Full:
                if self._error is not None and item is not _DONE:
                    self._raise_if_failed()

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            error = self._error
            if isinstance(error, CablekitError):
                raise error
            raise RuntimeError(f"segmentation pipeline stage failed: {error!r}") from error


def _unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64).reshape(3)
    n = np.linalg.norm(v)
    if not np.isfinite(n) or n == 0:
        raise InputError(f"action direction: expected a non-zero finite 3-vector, got {v.tolist()}")
    return v / n


def _plan_lookup(plan: list[ActionSamples]) -> dict[int, tuple[int, float]]:
    """``image index -> (action, d_g)`` of a delta_g plan."""
    out: dict[int, tuple[int, float]] = {}
    for samples in plan:
        for index, d in zip(
            samples.indices.tolist(), samples.gripper_displacement.tolist(), strict=True
        ):
            out[int(index)] = (int(samples.action), float(d))
    return out


def segment_sequence(
    sequence: Sequence,
    flow: Callable,
    config: SegmentationConfig | None = None,
    metric: MetricDepth | None = None,
    progress: Callable[[int], None] | None = None,
    options: SessionOptions | None = None,
    online: bool = False,
) -> SegmentationResult:
    """Run MSeg, MCor and the no-gripper ablation on a whole sequence (offline mode a).

    The target (last) image is read first; then only the frames the delta_g
    plan keeps are read and streamed through the two-stage pipeline. With
    ``online`` the frames come in the robot's order instead, the target last
    (:func:`~cablekit.interactive.online.segment_sequence_online`).

    Parameters
    ----------
    sequence : Sequence
    flow : FlowEstimator
    config : SegmentationConfig, optional
    metric : MetricDepth, optional
        Default: gripper depth and focal length from the sequence metadata.
    progress : callable, optional
        Called with the number of frames read so far after each frame.
    options : SessionOptions, optional
    online : bool
        Flow against each action's first kept image as frames arrive (mode c).

    Returns
    -------
    SegmentationResult, one ActionResult per action in order of appearance;
    its ``config`` has ``use_arm_masks`` resolved to True or False.

    Raises
    ------
    InputError
        ``config.use_arm_masks`` is True but the sequence has no arm masks.
    """
    if online:
        from cablekit.interactive.online import segment_sequence_online

        return segment_sequence_online(sequence, flow, config, metric, progress, options)
    cfg = config if config is not None else SegmentationConfig()
    metric = metric if metric is not None else metric_depth_for(sequence)
    plan = split_actions(sequence, cfg.delta_g)
    t0 = time.perf_counter()
    target = sequence.target_frame()
    read = time.perf_counter() - t0
    session: SegmentationSession | None = None
    done = 0
    try:
        for samples in plan:
            for index in samples.indices.tolist():
                t0 = time.perf_counter()
                frame = sequence[int(index)]
                read += time.perf_counter() - t0
                if session is None:
                    cfg = cfg.resolve_arm_masks(
                        frame.arm_mask is not None, sequence.metadata.poor_arm_masks
                    )
                    session = SegmentationSession(
                        flow, metric, cfg, target=target, plan=plan, options=options
                    )
                session.add_frame(frame)
                done += 1
                if progress is not None:
                    progress(done)
        if session is None:  # no action sample at all
            cfg = cfg.resolve_arm_masks(cfg.use_arm_masks is True, sequence.metadata.poor_arm_masks)
            session = SegmentationSession(
                flow, metric, cfg, target=target, plan=plan, options=options
            )
        result = session.result(sequence.name)
    except BaseException:
        # A frame that cannot be read, or Ctrl-C: stop the worker threads before the error
        # leaves, so none is still inside OpenCV when the interpreter exits (abort, 134).
        if session is not None:
            session.close()
        raise
    result.timings.read = read
    return result

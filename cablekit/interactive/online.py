"""Online MCor: flow each frame against its action's first image, map once the target arrives.

Paper 000 flows every kept image k from the target image ``T`` (Sec. III):
nothing can be flowed before ``T``, the last image, exists, and the robot waits
while all of them are. Here each kept image is flowed as it arrives against an
image that already exists, and ``T`` adds one flow per action.

Derivation
----------
Per action ``a`` let ``R`` be its first kept image (``a1``). Flows live in the
frame of their first image (DESIGN.md):

* ``phi_ak``, ``T -> k``:  ``I_k(p + phi_ak(p)) ~ I_T(p)`` (the paper's flow);
* ``psi_k``,  ``R -> k``:  ``I_k(q + psi_k(q)) ~ I_R(q)`` (computed online);
* ``phi_a1``, ``T -> R``:  ``I_R(p + phi_a1(p)) ~ I_T(p)`` (computed at the target).

The point seen at target pixel ``p`` lies at ``q(p) = p + phi_a1(p)`` in ``R``
and at ``q + psi_k(q)`` in image k, so flows compose:

    phi_ak(p) = phi_a1(p) + psi_k(q(p))                                    (O1)

and the relative flow of Eq. 1 is

    r_k(p) = phi_ak(p) - phi_a1(p) = psi_k(q(p)),                          (O2)

where ``q(p)`` does not depend on k. Everything MSeg, MCor and the ablation
compute at ``p`` is a function of the samples ``{(r_k(p), d_g,k, Z_k / f,
valid_k(p))}_k``: by (O2) these are the samples of ``R``'s pixel ``q(p)`` flowed
with ``psi_k``. So the moments of :mod:`cablekit.interactive.moments`
(``m_k = psi_k Z / f``, noise suppression ``|psi_k| <= tau_n`` and the MSeg count
``|psi_k| > tau_m`` per sample) are accumulated in ``R``'s frame as frames
arrive, and the moments at ``p`` are those at ``q(p)``:

    M_T(p) = M_R(q(p)).                                                    (O3)

**Nearest pixel, not bilinear.** The moments are sums over k of nonlinear
functions of ``r_k`` (squares, the tau_n / tau_m thresholds): at a fractional
``q`` they are not an interpolation of the neighbours' moments. A bilinear
resampling is the fit over a weighted union of the four neighbours' samples:
fractional counts ``S_a``, ``N_a(p)``, and at the cable's edge cable samples mixed
with background ones (lower ``R^2``, a blurred boundary). The nearest pixel
``round(q)`` keeps the exact sample set of one pixel within 0.5 px of ``q`` (the
error of reading the flow at the nearest pixel), whole counts and an exact fit
of that set. With it, (O3) is a gather, which commutes with every per-pixel
function; :func:`~cablekit.interactive.moments.finalize_moments` is one (given
the per-action scalars ``N_a``, ``sum d_g``, ``sum d_g^2``), so

    fit(M_R)(q(p)) = fit(M_R(q(p))):                                       (O4)

each action is fitted in ``R``'s frame when it ends (while the next action
runs) and after the target only its five result images are gathered
(:func:`~cablekit.interactive.reference_map.map_result_to_target`), the same
numbers as gathering the moments
(:func:`~cablekit.interactive.reference_map.map_moments_to_target`).

**Validity per sample, in R's frame.**

* arm masks: offline, sample k is invalid at ``p`` where image k's dilated arm
  mask covers ``p`` or ``p + phi_ak(p)``; online where it covers ``q`` or
  ``q + psi_k(q)``: the matched point is the same by (O1), the other test moves
  by ``phi_a1(p)``;
* photometric check: ``I_k(q + psi_k(q))`` against ``I_R(q)``, which is
  ``I_T(p)`` where ``phi_a1`` holds;
* forward-backward: on the pair actually flowed, ``|psi_k(q) + b_k(q + psi_k(q))|``
  with ``b_k`` the flow ``k -> R``;
* the reference: ``psi_1 = 0`` exactly (not computed); where ``R``'s dilated arm
  mask covers ``q`` the reference is invalid and the pixel undefined, as offline;
* the mapping: a target pixel whose ``round(q(p))`` lies outside ``R`` is
  undefined (NaN in every image, never masked), like a reference-invalid one;
* per-pixel depth (``pixel`` mode): ``Z_k`` is read at ``q`` instead of ``p``.

Where ``R`` and ``T`` coincide (``phi_a1 = 0``, ``I_R = I_T``), ``psi_k = phi_ak``,
``q = p``, and every quantity, the checks included, equals the offline one.

**Assumptions.** (1) The cable at ``T`` is close to where it was in ``R``: the
actions return to their start, so ``phi_a1`` is small and as reliable as a
short-baseline flow. A wrong ``phi_a1(p)`` moves pixel p's whole sample set; the
offline formulation depends on ``phi_a1`` as much (it subtracts it from every
``phi_ak``). (2) Pixels the arm hid in ``R`` stay undefined, as offline; growing
(``grow_occluded``) fills them in the target frame as it does offline. (3) The
fit, thresholds and growing are unchanged and run in the target frame.

**Cost.** Per action: ``R``'s image, its moments while it runs, then its five
fit images: independent of the number of frames. After the target: one flow
``T -> R`` per action and a gather of the images.

The oracle flow is refused: its files hold flows from the target only.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cablekit.errors import InputError
from cablekit.interactive.accumulator import ActionAccumulator, arm_invalid_mask
from cablekit.interactive.config import SegmentationConfig
from cablekit.interactive.depth import MetricDepth, metric_depth_for
from cablekit.interactive.pipeline import (
    SegmentationSession,
    SessionOptions,
    _FlowSample,
    _Sample,
)
from cablekit.interactive.reference_map import map_result_to_target, reference_pixels
from cablekit.interactive.result import ActionResult, SegmentationResult
from cablekit.sequence import ActionSamples, Frame, Sequence, split_actions


@dataclass
class OnlineTimings:
    """What the target costs online (seconds), beside :class:`StageTimings`.

    ``target_flows`` (count) and ``target_flow`` (s) of the ``T -> R`` flows;
    ``mapping`` (s) of the gathers; ``caught_up`` (s) waited at the target for
    the frames still in the stages (0 when stage 1 kept up); ``outside`` target
    pixels whose ``q(p)`` fell outside ``R``, per action.
    """

    target_flows: int = 0
    target_flow: float = 0.0
    mapping: float = 0.0
    caught_up: float = 0.0
    outside: dict[int, int] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {
            "target_flows": self.target_flows,
            "target_flow_s": self.target_flow,
            "mapping_s": self.mapping,
            "caught_up_s": self.caught_up,
            "outside_pixels": {str(k): v for k, v in self.outside.items()},
        }


@dataclass
class StageOneProgress:
    """Stage 1's work on one action so far: ``frames`` handed on (its reference included)
    and the ``seconds`` they took."""

    frames: int = 0
    seconds: float = 0.0


@dataclass(frozen=True)
class _ActionEnd:
    """Marker through both stages: the action's last sample was sent."""

    action: int


@dataclass(frozen=True)
class _TargetArrived:
    """Marker through stage 1: compute the action's ``T -> R`` flow."""

    frame: Frame
    action: int


@dataclass(frozen=True)
class _TargetFlow:
    """Marker through stage 2: the action's ``phi_a1``; map its result."""

    action: int
    flow: np.ndarray


class OnlineSegmentationSession(SegmentationSession):
    """A :class:`SegmentationSession` that flows every frame as it arrives (module docstring).

    Frames are given with :meth:`add_frame` in the robot's order, then the target
    with :meth:`set_target` (last: later frames are refused) and :meth:`result`.
    Stage 1 flows each kept frame against its action's first kept image ``R``;
    stage 2 accumulates in ``R``'s frame and fits each action when it ends (the
    plan's last sample of it, a frame of another action or of none, or the
    target). The target adds one ``T -> R`` flow per action and a gather.

    Parameters
    ----------
    flow, metric, config, plan, directions, options
        As for :class:`SegmentationSession` (no ``target``: it comes last).

    Examples
    --------
    >>> zero_flow = lambda a, b, index=None: np.zeros((8, 8, 2), np.float32)
    >>> s = OnlineSegmentationSession(zero_flow, MetricDepth(500.0, 1.0))
    >>> for k in range(5):
    ...     _ = s.add_frame(Frame(k, np.zeros((8, 8, 3), np.uint8),
    ...                           gripper_position=np.array([0.002 * k, 0, 0]), action=0))
    >>> s.set_target(Frame(5, np.zeros((8, 8, 3), np.uint8)))
    >>> r = s.result()
    >>> r.actions[0].n_samples, float(r.actions[0].c0[0, 0]), s.online_timings.target_flows
    (5, 0.0, 1)
    """

    def __init__(
        self,
        flow: Callable,
        metric: MetricDepth,
        config: SegmentationConfig | None = None,
        plan: list[ActionSamples] | None = None,
        directions: dict[int, np.ndarray] | None = None,
        options: SessionOptions | None = None,
    ) -> None:
        if getattr(flow, "name", "") == "oracle":
            raise InputError(
                "online: the oracle flow holds flows from the target image only; use a "
                "computed flow (--flow dis) or the offline mode"
            )
        super().__init__(flow, metric, config, None, plan, directions, options)
        self.online_timings = OnlineTimings()
        #: Per action id, what stage 1 has done; read from the caller's thread while it runs.
        self.stage1_progress: dict[int, StageOneProgress] = {}
        self._references: dict[int, Frame] = {}
        self._sent: list[int] = []
        self._last_sample = {int(s.action): int(s.indices[-1]) for s in plan or [] if len(s)}
        self._pending = 0
        self._idle = threading.Condition()
        if self.options.threaded:
            self._start_workers()

    # --- caller's thread --------------------------------------------------------------------

    def add_frame(self, frame: Frame) -> bool:
        """Add the next frame (returns True when kept); a frame of no action ends the open one."""
        if self._target is not None:
            raise InputError("add_frame: online, the target image is the last one")
        if self._plan is None and frame.action < 0:
            for state in list(self._online.values()):
                self._close_online(state)
        return super().add_frame(frame)

    def set_target(self, frame: Frame) -> None:
        """Give the target image: the ``T -> R`` flows and the mapping follow (one per action)."""
        self._check_target(frame)
        self._target_at = time.perf_counter()
        for state in list(self._online.values()):
            self._close_online(state)
        self._target = frame
        for action in self._sent:  # stage 2 maps one action while stage 1 flows the next
            self._dispatch(_TargetArrived(frame, action))

    def wait_caught_up(self) -> float:
        """Block until both stages have handled every frame sent so far; returns the seconds
        waited (0 when stage 1 kept up with the frames)."""
        t0 = time.perf_counter()
        with self._idle:
            while self._pending > 0 and self._error is None:
                self._idle.wait(0.05)
        self._raise_if_failed()
        return time.perf_counter() - t0

    def held_bytes(self) -> int:
        """Bytes of the images the session holds: the references, the running action's
        moments, the fitted actions; independent of the number of frames."""
        arrays: list[np.ndarray | None] = [np.asarray(f.rgb) for f in self._references.values()]
        for result in self._results:
            arrays += [getattr(result, n) for n in ActionResult.IMAGES] + [result.valid_count]
        acc = self._accumulator
        if acc is not None:
            m = acc.moments
            arrays += [m.sum_m, m.sum_m2, m.sum_mg, m.abs2_and_count, m.excluded_count]
            arrays += [m.excluded_g, m.reference_invalid, acc.reference]
        return sum(a.nbytes for a in arrays if a is not None)

    def _submit(self, sample: _Sample) -> None:
        if sample.action not in self._sent:
            self._sent.append(sample.action)
        self._dispatch(sample)
        if self._last_sample.get(sample.action) == int(sample.frame.index):
            self._dispatch(_ActionEnd(sample.action))

    def _close_online(self, state) -> None:
        super()._close_online(state)
        self._dispatch(_ActionEnd(state.action))

    def _dispatch(self, item) -> None:  # type: ignore[override]
        with self._idle:
            self._pending += 1
        super()._dispatch(item)

    # --- stage 1 ----------------------------------------------------------------------------

    def _compute_flow(self, item):  # type: ignore[override]
        """Stage 1: ``psi_k`` against the action's reference, or the ``T -> R`` flows."""
        if isinstance(item, _ActionEnd):
            return item
        if isinstance(item, _TargetArrived):
            return self._target_flow(item)
        t0 = time.perf_counter()
        out = self._flow_sample(item)
        progress = self.stage1_progress.setdefault(item.action, StageOneProgress())
        progress.seconds += time.perf_counter() - t0
        progress.frames += 1
        return out

    def _flow_sample(self, item: _Sample) -> _FlowSample:
        """``psi_k`` of one kept frame against its action's reference (``R`` itself: zero)."""
        reference = self._references.get(item.action)
        if reference is None:
            self._references[item.action] = item.frame
            return self._reference_sample(item)
        t0 = time.perf_counter()
        frame = item.frame
        flow = self.flow(reference.rgb, frame.rgb, index=int(frame.index))
        invalid = None
        cfg = self.config
        if cfg.use_arm_masks is not False and frame.arm_mask is not None:
            follow = flow if cfg.arm_follow_flow else None
            invalid = arm_invalid_mask(frame.arm_mask, cfg.arm_margin, follow)
        backward = self.flow(frame.rgb, reference.rgb) if cfg.fb_max is not None else None
        scale = self.metric.scale(frame.depth)
        self.timings.flow += time.perf_counter() - t0
        image = frame.rgb if cfg.photometric_max is not None else None
        return _FlowSample(
            item.action, item.d_g, flow, scale, int(frame.index), invalid, image, backward
        )

    def _reference_sample(self, sample: _Sample) -> _FlowSample:
        """``R`` itself: ``psi_1 = 0``; invalid where its dilated arm mask covers it."""
        frame = sample.frame
        rgb = np.asarray(frame.rgb)
        invalid = None
        if self.config.use_arm_masks is not False and frame.arm_mask is not None:
            invalid = arm_invalid_mask(frame.arm_mask, self.config.arm_margin)
        zero = np.zeros((*rgb.shape[:2], 2), np.float32)
        scale = self.metric.scale(frame.depth)
        return _FlowSample(sample.action, sample.d_g, zero, scale, int(frame.index), invalid, rgb)

    def _target_flow(self, item: _TargetArrived) -> _TargetFlow:
        """``phi_a1 = T -> R`` of one action (all its samples were sent before)."""
        t0 = time.perf_counter()
        reference = self._references[item.action]
        flow = self.flow(item.frame.rgb, reference.rgb, index=int(reference.index))
        self.online_timings.target_flows += 1
        self.online_timings.target_flow += time.perf_counter() - t0
        return _TargetFlow(item.action, flow)

    # --- stage 2 ----------------------------------------------------------------------------

    def _correlate(self, item) -> None:  # type: ignore[override]
        try:
            if isinstance(item, _ActionEnd):
                if self._accumulator is not None and self._accumulator.action == item.action:
                    self._finish_action()
            elif isinstance(item, _TargetFlow):
                self._finish_action()
                self._map_to_target(item)
            else:
                super()._correlate(item)
        finally:
            with self._idle:
                self._pending -= 1
                self._idle.notify_all()

    def _new_accumulator(self, item: _FlowSample) -> ActionAccumulator:
        """The moments of a new action in its reference's frame (``item`` is ``R``)."""
        return ActionAccumulator(item.action, item.flow.shape[:2], self.config, item.image)

    def _map_to_target(self, item: _TargetFlow) -> None:
        """(O3, O4): the fitted action gathered at ``round(p + phi_a1(p))``."""
        t0 = time.perf_counter()
        k = next(i for i, r in enumerate(self._results) if r.action == item.action)
        source, inside = reference_pixels(item.flow)
        self.online_timings.outside[item.action] = int(inside.size - np.count_nonzero(inside))
        self._results[k] = map_result_to_target(self._results[k], source, inside)
        del self._references[item.action]
        self.online_timings.mapping += time.perf_counter() - t0


def segment_sequence_online(
    sequence: Sequence,
    flow: Callable,
    config: SegmentationConfig | None = None,
    metric: MetricDepth | None = None,
    progress: Callable[[int], None] | None = None,
    options: SessionOptions | None = None,
) -> SegmentationResult:
    """:func:`~cablekit.interactive.pipeline.segment_sequence` in the online order.

    The kept frames of the delta_g plan (the robot knows its commanded motion,
    so the same samples as offline) are read and sent in image order, each
    flowed against its action's first kept image as it comes; then, once both
    stages have caught up (frames are read faster than a camera delivers them;
    see :attr:`OnlineTimings.caught_up`), the target image is read and given.
    ``result.timings.latency`` is the time from the target to the result.

    Returns
    -------
    SegmentationResult in the target frame, with ``online`` set
    (:meth:`OnlineTimings.to_dict`).
    """
    cfg = config if config is not None else SegmentationConfig()
    metric = metric if metric is not None else metric_depth_for(sequence)
    plan = split_actions(sequence, cfg.delta_g)
    session: OnlineSegmentationSession | None = None
    read = 0.0
    try:
        done = 0
        for index in [int(i) for samples in plan for i in samples.indices.tolist()]:
            t0 = time.perf_counter()
            frame = sequence[index]
            read += time.perf_counter() - t0
            if session is None:
                cfg = cfg.resolve_arm_masks(
                    frame.arm_mask is not None, sequence.metadata.poor_arm_masks
                )
                session = OnlineSegmentationSession(flow, metric, cfg, plan=plan, options=options)
            session.add_frame(frame)
            done += 1
            if progress is not None:
                progress(done)
        if session is None:  # no action sample at all
            cfg = cfg.resolve_arm_masks(cfg.use_arm_masks is True, sequence.metadata.poor_arm_masks)
            session = OnlineSegmentationSession(flow, metric, cfg, plan=plan, options=options)
        caught_up = session.wait_caught_up()
        t0 = time.perf_counter()
        target = sequence.target_frame()
        read += time.perf_counter() - t0
        session.set_target(target)
        result = session.result(sequence.name)
    except BaseException:
        if session is not None:
            session.close()
        raise
    session.online_timings.caught_up = caught_up
    result.timings.read = read
    result.online = session.online_timings.to_dict()
    return result

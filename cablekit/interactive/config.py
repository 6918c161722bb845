"""Thresholds of interactive segmentation (MCor paper, Table II and Table III).

One frozen dataclass, :class:`SegmentationConfig`, holds every threshold of
MSeg (Eq. 1), MCor (Eq. 2-4) and the no-gripper ablation. The defaults are
Table II and the ``beta = 0.4`` row of Table III (the parameters the paper used
for Fig. 4 and the multi-grasp experiment); :meth:`SegmentationConfig.from_beta`
picks another row of Table III.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from cablekit.errors import InputError

#: Table III of the MCor paper: ``beta -> (tau_s, c0_min, R2_min)`` optimising F_beta on validation.
TABLE_III: dict[float, tuple[float, float, float]] = {
    1.0: (0.31, 0.17, 0.66),
    0.5: (0.47, 0.20, 0.77),
    0.4: (0.47, 0.18, 0.86),
    0.3: (0.47, 0.36, 0.92),
}


@dataclass(frozen=True)
class SegmentationConfig:
    """Every threshold of MSeg, MCor and the no-gripper ablation.

    Parameters
    ----------
    delta_g : float
        Minimum gripper sample displacement, metres (Table II: 0.001).
    tau_m : float
        MSeg motion threshold on ``|phi_ak - phi_a1|``, pixels (Eq. 1, Table II: 2.0).
    tau_n : float
        MCor noise suppression threshold, pixels (Table II: 0.67); relative flow
        with ``|r| <= tau_n`` is set to 0.
    tau_s : float
        MSeg relative segmentation count threshold, ``0 <= tau_s <= 1`` (Table III).
    c0_min : float
        MCor interactivity threshold on ``|c0|`` (dimensionless: metres of
        flow per metre of gripper motion; Table III).
    r2_min : float
        MCor coefficient-of-determination threshold (Table III).
    std_min : float
        No-gripper ablation: threshold on the standard deviation of the
        projected metric flow ``d_phi``, metres. Not given by the paper; the
        default 0.003 m is ~2 px at 1 m with the CMCor camera (a cable moved
        +-10 px by a triangle wave has a std of ~6 px).
    """

    delta_g: float = 0.001
    tau_m: float = 2.0
    tau_n: float = 0.67
    tau_s: float = 0.47
    c0_min: float = 0.18
    r2_min: float = 0.86
    std_min: float = 0.003

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not np.isfinite(value) or value < 0:
                raise InputError(f"{f.name}: expected a finite non-negative number, got {value!r}")
        if self.tau_s > 1:
            raise InputError(f"tau_s: expected a value in [0, 1], got {self.tau_s}")

    @classmethod
    def from_beta(cls, beta: float, **overrides: float) -> SegmentationConfig:
        """The Table III row optimising ``F_beta`` (``beta`` in 1.0, 0.5, 0.4, 0.3).

        Parameters
        ----------
        beta : float
            F-score weight of recall; the row's ``tau_s, c0_min, R2_min`` are used.
        **overrides
            Any other field, e.g. ``std_min=0.004``.

        Examples
        --------
        >>> SegmentationConfig.from_beta(0.3).c0_min
        0.36
        """
        for key, (tau_s, c0_min, r2_min) in TABLE_III.items():
            if abs(float(beta) - key) < 1e-9:
                values = {"tau_s": tau_s, "c0_min": c0_min, "r2_min": r2_min}
                values.update(overrides)
                return cls(**values)
        raise InputError(
            f"beta: expected one of the Table III rows {sorted(TABLE_III)}, got {beta}"
        )

    def with_thresholds(self, **changes: float | None) -> SegmentationConfig:
        """A copy with the given fields replaced; ``None`` values are ignored."""
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    def to_dict(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> SegmentationConfig:
        names = {f.name for f in fields(cls)}
        return cls(**{k: float(v) for k, v in data.items() if k in names})

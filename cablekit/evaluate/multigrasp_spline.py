"""The cable spline of multi-grasp votes and its endpoint check (Sec. V-B and Fig. 6 of the MCor paper).

:func:`spline_checks` fits the 2D B-spline through the >= 2-vote segments of
each explored cable (:class:`~cablekit.evaluate.multigrasp.MultiGraspCable`)
and checks whether its ends match the cable's true endpoints (the paper: 8 of
9 cables with >= 3 grasps); :func:`spline_markdown` is the report's text.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from cablekit.evaluate.multigrasp import MultiGraspCable
from cablekit.evaluate.report import markdown_table
from cablekit.grasp import CableSpline, CableSplineConfig, cable_spline, end_error

#: The paper's spline result: 8 of 9 cables with >= 3 grasps had both endpoints matched.
PAPER_SPLINE_MATCHES = (8, 9)


@dataclass(frozen=True)
class SplineCheck:
    """The 2D B-spline of one cable's >= 2-vote segments and its endpoint check.

    Attributes
    ----------
    name : str
    n_grasps : int
    spline : CableSpline or None
        None when no segment has enough votes.
    matched : bool
        Both spline ends lie within the tolerance of the true endpoints.
    end_error_px : float
        Larger of the two end distances (best pairing), pixels; inf without a spline.
    tolerance_px : float
    """

    name: str
    n_grasps: int
    spline: CableSpline | None
    matched: bool
    end_error_px: float
    tolerance_px: float


def spline_check(cable: MultiGraspCable, config: CableSplineConfig | None = None) -> SplineCheck:
    """Fit the cable spline to all votes and compare its ends with the true endpoints."""
    spline = cable_spline(cable.votes(), config)
    tol = float(cable.endpoint_tolerance_px)
    if spline is None or cable.true_endpoints is None:
        return SplineCheck(cable.name, cable.n_grasps, spline, False, float("inf"), tol)
    error = end_error(spline.endpoints, cable.true_endpoints)
    return SplineCheck(cable.name, cable.n_grasps, spline, bool(error <= tol), error, tol)


def spline_checks(
    cables: Sequence[MultiGraspCable],
    min_grasps: int = 3,
    config: CableSplineConfig | None = None,
) -> list[SplineCheck]:
    """:func:`spline_check` for every cable explored with at least ``min_grasps`` grasps."""
    return [spline_check(c, config) for c in cables if c.n_grasps >= min_grasps]


def spline_markdown(checks: Sequence[SplineCheck]) -> str:
    """The spline endpoint result: count of matched cables and a per-cable table."""
    n = len(checks)
    k = sum(c.matched for c in checks)
    pm, pn = PAPER_SPLINE_MATCHES
    k2 = sum(bool(c.end_error_px <= 2.0 * c.tolerance_px) for c in checks)
    head = (
        f"Splines through the >= 2-vote segments matched both true endpoints of **{k} of {n}** "
        f"cables with at least three grasps (paper: {pm} of {pn}); {k2} of {n} within twice "
        "the tolerance."
    )
    rows = [
        [
            c.name,
            str(c.n_grasps),
            "yes" if c.matched else "no",
            "–" if not np.isfinite(c.end_error_px) else f"{c.end_error_px:.1f}",
            f"{c.tolerance_px:.1f}",
        ]
        for c in checks
    ]
    return (
        head
        + "\n\n"
        + markdown_table(
            ["Cable", "Grasps", "Ends matched", "End error (px)", "Tolerance (px)"], rows
        )
    )

"""One direction along the cable in every view: orienting the 2D curves consistently.

A detected 2D curve runs from one end of the cable to the other, but which end
is ``u = 0`` differs from view to view. Views along a trajectory see the cable
in similar directions, so neighbouring views are compared directly: after
removing the image translation between them (their centroids), each point of
one curve is paired with the nearest point of the other and their unit
tangents are compared. The mean dot product is near +1 for curves running the
same way and near -1 for opposite ones, regardless of where either curve is cut
short (occlusion, image border). The views are oriented outward from the
reference through their neighbours; a view whose agreement stays below
``min_agreement`` in magnitude cannot be oriented and is reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cablekit.detect.spline import BSplineCurve


@dataclass(frozen=True)
class Orientation:
    """Result of :func:`orient_curves_consistently`.

    Attributes
    ----------
    curves : list of BSplineCurve
        The curves, reversed where needed, in input order.
    reversed : (n,) bool array
        Which curves were reversed.
    agreement : (n,) float array
        Signed tangent agreement with the neighbour each view was oriented
        against, in ``[-1, 1]`` (1 for the reference).
    oriented : (n,) bool array
        Views whose orientation is reliable (``|agreement| >= min_agreement``).
    """

    curves: list[BSplineCurve]
    reversed: np.ndarray
    agreement: np.ndarray
    oriented: np.ndarray


def tangent_agreement(a: BSplineCurve, b: BSplineCurve, n: int = 120) -> float:
    """Mean dot product of the unit tangents of ``b`` and of the nearest points of ``a``.

    Both curves are centred on their centroids first (the translation between
    neighbouring views). Returns a value in ``[-1, 1]``: +1 when ``b`` runs the
    same way as ``a``, -1 when it runs the other way, near 0 when undecidable.
    """
    u = np.linspace(0.0, 1.0, n)
    pa, pb = a(u), b(u)
    ta, tb = a.tangent(u), b.tangent(u)
    pa = pa - pa.mean(axis=0)
    pb = pb - pb.mean(axis=0)
    d2 = ((pb[:, None, :] - pa[None, :, :]) ** 2).sum(axis=2)
    nearest = d2.argmin(axis=1)
    dots = (tb * ta[nearest]).sum(axis=1)
    return float(np.mean(dots))


def orient_curves_consistently(
    curves: list[BSplineCurve], reference: int, min_agreement: float = 0.3
) -> Orientation:
    """Orient every curve like the reference, through the chain of neighbouring views.

    Parameters
    ----------
    curves : list of n BSplineCurve
        2D curves in trajectory order, pixels.
    reference : int
        Index of the view whose direction is kept.
    min_agreement : float
        Smallest ``|tangent_agreement|`` that counts as oriented.

    Returns
    -------
    Orientation
    """
    n = len(curves)
    out = list(curves)
    rev = np.zeros(n, dtype=bool)
    agree = np.ones(n)
    ok = np.ones(n, dtype=bool)
    for step in (1, -1):
        anchor = reference
        i = reference + step
        while 0 <= i < n:
            a = tangent_agreement(out[anchor], curves[i])
            if abs(a) < min_agreement and anchor != reference:
                # a poorly oriented neighbour: compare with the reference too
                a_ref = tangent_agreement(out[reference], curves[i])
                if abs(a_ref) > abs(a):
                    a = a_ref
            agree[i] = abs(a)
            ok[i] = abs(a) >= min_agreement
            if a < 0:
                out[i] = curves[i].reversed()
                rev[i] = True
            if ok[i]:
                anchor = i
            i += step
    return Orientation(out, rev, agree, ok)

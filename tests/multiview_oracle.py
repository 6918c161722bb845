"""Clarity-first reference implementations of the multi-view geometry, for tests and benchmarks.

* :func:`nearest_point_loop` - the nearest point to a sample's rays, Eq. 4-5 of
  the multi-view paper written out ray by ray in Python: the oracle of
  :func:`cablekit.multiview.triangulate.nearest_points` and the reference of
  benchmarks/bench_triangulate.py.

Nothing here is fast on purpose; it is written to be obviously right.
"""

from __future__ import annotations

import numpy as np


def nearest_point_loop(origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Nearest point to the rays of every sample, ``x = (sum_i V_i)^-1 sum_i V_i t_i`` (Eq. 4-5).

    Parameters
    ----------
    origins : (n_s, n_p, 3) float array
        Ray origins ``t_i`` (camera centres), metres.
    directions : (n_s, n_p, 3) float array
        Unit ray directions ``v_i``.

    Returns
    -------
    (n_s, 3) float array
        The nearest point of each sample, metres.
    """
    n_s, n_p = origins.shape[:2]
    out = np.empty((n_s, 3))
    for j in range(n_s):
        A = np.zeros((3, 3))
        b = np.zeros(3)
        for i in range(n_p):
            v = directions[j, i].reshape(3, 1)
            V = np.eye(3) - v @ v.T
            A += V
            b += V @ origins[j, i]
        out[j] = np.linalg.inv(A) @ b
    return out

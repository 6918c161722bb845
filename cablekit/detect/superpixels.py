"""Superpixels inside the cable mask and their region adjacency graph (Sec. II, multi-view paper).

MaskSLIC (SLIC restricted to a region of interest) partitions the mask into
superpixels about as long as the cable is wide; the region adjacency graph (RAG)
has one node per superpixel, carrying its centroid, and an undirected,
unweighted edge between touching superpixels.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from skimage import measure
from skimage.segmentation import slic

from cablekit.errors import InputError


@dataclass(frozen=True)
class SuperpixelConfig:
    """Settings of :func:`mask_superpixels`.

    Attributes
    ----------
    length_per_width : float
        Target superpixel length along the cable, in cable widths.
    compactness : float
        SLIC compactness (high: compact superpixels), scaled by 0.01 for the
        0 / 1 intensities of the mask.
    min_segments, max_segments : int
        Bounds on the number of superpixels.
    """

    length_per_width: float = 1.5
    compactness: float = 20.0
    min_segments: int = 4
    max_segments: int = 400


@dataclass(frozen=True)
class RegionAdjacencyGraph:
    """Superpixels and which touch which.

    Attributes
    ----------
    labels : (H, W) int array
        Superpixel label per pixel, 0 outside the mask; labels 1..N.
    centroids : (N, 2) float array
        Centroid ``(u, v)`` (column, row) of superpixel ``k + 1`` in row ``k``.
    areas : (N,) int array
        Pixels per superpixel.
    edges : (E, 2) int array
        Node pairs ``(a, b)``, ``a < b``, 0-based, of touching superpixels.
    """

    labels: np.ndarray
    centroids: np.ndarray
    areas: np.ndarray
    edges: np.ndarray

    @property
    def n_nodes(self) -> int:
        return len(self.centroids)

    def degrees(self) -> np.ndarray:
        """Number of neighbours of every node, (N,)."""
        return np.bincount(self.edges.ravel(), minlength=self.n_nodes)


def cable_width(mask: np.ndarray) -> float:
    """Typical cable width in pixels, ``2 d - 1`` for the mean distance ``d`` on the ridge.

    ``d`` is the distance transform (to the nearest background pixel centre) where
    it is a local maximum across the cable; a band of ``w`` pixels has ``d = (w + 1) / 2``.
    """
    dist = ndimage.distance_transform_edt(mask)
    if not dist.any():
        return 0.0
    ridge = (dist >= ndimage.maximum_filter(dist, size=3)) & (dist > 0)
    return float(max(2.0 * np.mean(dist[ridge]) - 1.0, 1.0))


def mask_superpixels(
    mask: np.ndarray, config: SuperpixelConfig | None = None, width: float | None = None
) -> np.ndarray:
    """MaskSLIC superpixels of the cable mask, ``(H, W)`` int labels (0 outside the mask).

    The mask alone drives the clustering (SLIC on the binary mask, spatial
    proximity only).

    Parameters
    ----------
    mask : (H, W) bool array
        Cable mask.
    config : SuperpixelConfig, optional
    width : float, optional
        Cable width in pixels, when the caller already has :func:`cable_width`
        of this mask; computed here if None.
    """
    cfg = config or SuperpixelConfig()
    m = np.asarray(mask, dtype=bool)
    if m.ndim != 2:
        raise InputError(f"mask: expected an (H, W) array, got shape {m.shape}")
    area = int(m.sum())
    if area == 0:
        raise InputError("mask: no cable pixel in the mask")
    width = max(cable_width(m) if width is None else width, 1.0)
    n_segments = area / (cfg.length_per_width * width * width)
    n_segments = int(np.clip(round(n_segments), cfg.min_segments, cfg.max_segments))
    with warnings.catch_warnings():
        # SLIC seeds a mask by k-means from mask pixels; on a thin mask a cluster may stay
        # empty and keeps its initial seed (still a mask pixel), so the warning is dropped
        warnings.filterwarnings("ignore", "One of the clusters is empty", UserWarning)
        return slic(
            m.astype(np.float64),
            n_segments=n_segments,
            compactness=cfg.compactness * 0.01,
            mask=m,
            channel_axis=None,
            start_label=1,
        )


def region_adjacency_graph(labels: np.ndarray) -> RegionAdjacencyGraph:
    """RAG of a label image: centroids and 8-connected neighbour pairs (Sec. II).

    Parameters
    ----------
    labels : (H, W) int array
        Labels > 0, 0 = background. Relabelled 1..N, one label per 4-connected
        piece (so labels need not be consecutive, and a label in two pieces
        gives two nodes).
    """
    lab = np.asarray(labels)
    if lab.ndim != 2:
        raise InputError(f"labels: expected an (H, W) array, got shape {lab.shape}")
    # a superpixel in several pieces would have its centroid between them, off the
    # cable: every 4-connected piece becomes a node of its own
    lab, n = measure.label(lab, background=0, connectivity=1, return_num=True)
    rows, cols = np.nonzero(lab)
    ids = lab[rows, cols] - 1
    areas = np.bincount(ids, minlength=n)
    centroids = (
        np.column_stack([np.bincount(ids, cols, minlength=n), np.bincount(ids, rows, minlength=n)])
        / np.maximum(areas, 1)[:, None]
    )
    pairs = []
    for a, b in (
        (lab[:, :-1], lab[:, 1:]),
        (lab[:-1, :], lab[1:, :]),
        (lab[:-1, :-1], lab[1:, 1:]),
        (lab[:-1, 1:], lab[1:, :-1]),
    ):
        touch = (a != b) & (a > 0) & (b > 0)
        pairs.append(np.column_stack([a[touch], b[touch]]))
    p = np.concatenate(pairs) - 1
    p = np.sort(p, axis=1)
    edges = np.unique(p, axis=0) if len(p) else np.empty((0, 2), dtype=np.int64)
    return RegionAdjacencyGraph(lab, centroids, areas, edges.astype(np.int64))

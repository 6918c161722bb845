"""Cable terminals and the ordered walk over the superpixel graph (Sec. II, multi-view paper).

Terminals are the graph nodes with exactly one neighbour. The walk orders the
nodes from one terminal to the other. A ragged mask gives a graph with small
loops and side branches, so the walk is the longest path of the graph's
minimum spanning tree (edges weighted by centroid distance): on a chain it is
the chain, elsewhere it runs along the cable and skips the spurs.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix, spmatrix
from scipy.sparse.csgraph import connected_components, dijkstra, minimum_spanning_tree

from cablekit.detect.superpixels import RegionAdjacencyGraph
from cablekit.errors import InputError


def terminals(graph: RegionAdjacencyGraph) -> np.ndarray:
    """Nodes with exactly one neighbour (the cable's terminals), 0-based, (K,)."""
    return np.flatnonzero(graph.degrees() == 1)


def _tree(graph: RegionAdjacencyGraph, nodes: np.ndarray):
    """Minimum spanning tree over ``nodes`` weighted by centroid distance (sparse, symmetric)."""
    n = graph.n_nodes
    keep = np.zeros(n, dtype=bool)
    keep[nodes] = True
    e = graph.edges[keep[graph.edges[:, 0]] & keep[graph.edges[:, 1]]]
    w = np.linalg.norm(graph.centroids[e[:, 0]] - graph.centroids[e[:, 1]], axis=1)
    w = np.maximum(w, 1e-9)
    mst = minimum_spanning_tree(coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr())
    return mst + mst.T


def _path(predecessors: np.ndarray, start: int, end: int) -> list[int]:
    path = [end]
    while path[-1] != start:
        path.append(int(predecessors[path[-1]]))
    return path[::-1]


def _farthest(distances: np.ndarray, nodes: np.ndarray) -> int:
    """The node of ``nodes`` farthest from the Dijkstra source (unreachable ones never)."""
    d = distances[nodes]
    return int(nodes[np.argmax(np.where(np.isfinite(d), d, -1))])


def tree_diameter_path(tree: spmatrix, nodes: np.ndarray | None = None) -> np.ndarray:
    """The longest path of a tree (its diameter) by two Dijkstra passes.

    Dijkstra from ``nodes[0]`` finds the farthest node ``a``; Dijkstra from
    ``a`` finds the farthest node ``b``; the path runs from ``a`` to ``b``.

    Parameters
    ----------
    tree : (N, N) sparse matrix
        Symmetric edge weights of a tree (or forest), e.g. a minimum spanning
        tree plus its transpose; zero entries are not edges.
    nodes : (K,) int array, optional
        The nodes of the tree to search (default: all ``N``, starting from 0).

    Returns
    -------
    (L,) int64 array of node indices from ``a`` to ``b``.
    """
    nodes = np.arange(tree.shape[0]) if nodes is None else np.asarray(nodes)
    a = _farthest(dijkstra(tree, indices=int(nodes[0])), nodes)
    da, pred = dijkstra(tree, indices=a, return_predecessors=True)
    return np.asarray(_path(pred, a, _farthest(da, nodes)), dtype=np.int64)


def ordered_walk(graph: RegionAdjacencyGraph, min_area_fraction: float = 0.25) -> np.ndarray:
    """Nodes ordered from one terminal to the other along the cable, 0-based, (L,).

    The walk is the longest shortest path of the minimum spanning tree of the
    largest connected part of the graph (a terminal to the farthest terminal).
    Slivers (superpixels smaller than ``min_area_fraction`` of the median) are
    left out: their centroids can lie off the cable's axis.

    Parameters
    ----------
    graph : RegionAdjacencyGraph
    min_area_fraction : float

    Returns
    -------
    (L,) int array of node indices; a single node when the graph has one node.
    """
    n = graph.n_nodes
    if n == 0:
        raise InputError("graph: no superpixel to walk over")
    if n == 1 or len(graph.edges) == 0:
        return np.array([int(np.argmax(graph.areas))])
    big = graph.areas >= min_area_fraction * np.median(graph.areas)
    e = graph.edges[big[graph.edges[:, 0]] & big[graph.edges[:, 1]]]
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, comp = connected_components(adj, directed=False)
    sizes = np.bincount(comp, weights=graph.areas * big)
    nodes = np.flatnonzero((comp == int(np.argmax(sizes))) & big)
    if nodes.size == 1:
        return nodes
    return tree_diameter_path(_tree(graph, nodes), nodes)

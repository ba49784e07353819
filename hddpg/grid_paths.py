"""Distances on an occupancy grid: from the walls (an exact Euclidean distance transform) and
along the free space (geodesic, Dijkstra on the 8-connected cells).

Shared by the policy server (goal checks, progress, recoveries) and the trainer (draws, the
geodesic reward, evaluation's shortest paths), so both measure a world the same way. Cells are
indexed ``[row, col]`` with row 0 at the grid's origin (the lowest y), as in an OccupancyGrid.

The distance transform is :func:`scipy.ndimage.distance_transform_edt` (exact, linear in the
cells); the geodesic is :func:`scipy.sparse.csgraph.dijkstra` on the graph of free cells with
edge lengths 1 and sqrt(2) cells, on a grid coarsened (conservatively: a coarse cell is free only
when all its fine cells are) to at most ``max_nodes`` cells, so its cost stays bounded on any map.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage, sparse
from scipy.sparse import csgraph

MAX_GEODESIC_NODES = 250_000
"""Cells of the grid the geodesic runs on, at most (finer maps are coarsened)."""


def surface_distance(walls: np.ndarray, resolution: float) -> np.ndarray:
    """Each cell's signed distance (m, float32) from the walls' surface, the boundary between
    wall and free cells: positive in free cells, negative inside walls (inf everywhere when the
    grid has no wall, -inf when it has no free cell)."""
    walls = np.asarray(walls, dtype=bool)
    out = np.empty(walls.shape, dtype=np.float32)
    free = ~walls
    if walls.any():
        out[free] = (ndimage.distance_transform_edt(free) * resolution - resolution / 2)[free]
    else:
        out[free] = np.inf
    if free.any():
        out[walls] = -(ndimage.distance_transform_edt(walls) * resolution - resolution / 2)[walls]
    else:
        out[walls] = -np.inf
    return out


def components(traversable: np.ndarray) -> np.ndarray:
    """Labels of the 8-connected regions of ``traversable`` cells (0: not traversable)."""
    labels, _ = ndimage.label(traversable, structure=np.ones((3, 3), dtype=bool))
    return labels


def coarsening(shape: tuple[int, int], max_nodes: int = MAX_GEODESIC_NODES) -> int:
    """The block size (cells per side) that brings ``shape`` to at most ``max_nodes`` cells."""
    return max(1, math.ceil(math.sqrt(shape[0] * shape[1] / max_nodes)))


def coarsen(traversable: np.ndarray, block: int) -> np.ndarray:
    """``traversable`` in blocks of ``block`` x ``block`` cells: a block is traversable only when
    every cell of it is (a partial block at the edge counts its missing cells as blocked)."""
    if block == 1:
        return np.asarray(traversable, dtype=bool)
    rows, cols = traversable.shape
    r, c = -(-rows // block), -(-cols // block)
    padded = np.zeros((r * block, c * block), dtype=bool)
    padded[:rows, :cols] = traversable
    return padded.reshape(r, block, c, block).all(axis=(1, 3))


def _graph(free: np.ndarray) -> sparse.csr_matrix:
    """The 8-connected graph of ``free`` cells, edge lengths in cells; a diagonal step needs both
    cells beside it free (it may not cut a wall's corner)."""
    rows, cols = free.shape
    padded = np.pad(free, 1)
    index = np.arange(rows * cols).reshape(rows, cols)

    def shifted(dr: int, dc: int) -> np.ndarray:
        return padded[1 + dr: 1 + dr + rows, 1 + dc: 1 + dc + cols]

    heads, tails, lengths = [], [], []
    for dr, dc in ((0, 1), (1, 0), (1, 1), (1, -1)):
        ok = free & shifted(dr, dc)
        if dr and dc:
            ok &= shifted(dr, 0) & shifted(0, dc)
        src = index[ok]
        heads.append(src)
        tails.append(src + dr * cols + dc)
        lengths.append(np.full(src.size, math.hypot(dr, dc)))
    h, t, w = np.concatenate(heads), np.concatenate(tails), np.concatenate(lengths)
    n = rows * cols
    return sparse.csr_matrix((np.concatenate([w, w]), (np.concatenate([h, t]), np.concatenate([t, h]))), shape=(n, n))


def geodesic_from(traversable: np.ndarray, resolution: float, source: tuple[int, int],
                  max_nodes: int = MAX_GEODESIC_NODES) -> np.ndarray:
    """Each cell's shortest distance (m, float32) to the cell ``source`` along traversable cells
    (inf where none leads), on the grid coarsened to at most ``max_nodes`` cells and returned at
    the full resolution."""
    block = coarsening(traversable.shape, max_nodes)
    free = coarsen(traversable, block)
    rows, cols = free.shape
    sr, sc = min(source[0] // block, rows - 1), min(source[1] // block, cols - 1)
    if not free[sr, sc]:
        return np.full(traversable.shape, np.inf, dtype=np.float32)
    dist = csgraph.dijkstra(_graph(free), directed=False, indices=sr * cols + sc).reshape(rows, cols)
    dist = (dist * resolution * block).astype(np.float32)
    full = np.repeat(np.repeat(dist, block, axis=0), block, axis=1)[: traversable.shape[0], : traversable.shape[1]]
    return np.where(traversable, full, np.float32(np.inf))

"""The distilled policy's map crop as one compiled loop (same cells as the numpy lookup).

``planner.distilled_policy.features`` samples the known static map and the
visibility grid on a robot-centred lattice, four sub-samples a crop cell, and
keeps per crop cell whether any sub-sample is occupied (or unseen); a sub-sample
outside the map counts as both. In numpy that is about a dozen temporaries of
the lattice's size per tick; the loop here computes each sub-sample's cell with
the same float arithmetic in the same order (so the same cells: the test
``tests/planner/test_crop_kernel.py`` checks bit-equality) and writes only the
two outputs.

The numpy path runs where numba cannot be imported or ``PEEKPASS_KERNELS=numpy``
(``planner.pair_kernels.fast``).
"""

from __future__ import annotations

import numpy as np

from planner import pair_kernels
from planner.pair_kernels import numba

__all__ = ["crop_cells"]

if numba is not None:

    @numba.njit(cache=True, nogil=True)
    def _crop(occupied, visible, base_col, base_row, inv_res, c, s, lx, ly, out_occ, out_unseen):  # type: ignore[no-untyped-def]
        rows, cols = occupied.shape
        for k in range(out_occ.size):
            occ = False
            unseen = False
            for q in range(4):
                i = 4 * k + q
                col_f = base_col + (lx[i] * c - ly[i] * s) * inv_res
                row_f = base_row + (lx[i] * s + ly[i] * c) * inv_res
                if col_f >= 0.0 and col_f < cols and row_f >= 0.0 and row_f < rows:
                    row = int(min(max(row_f, 0.0), rows - 1))
                    col = int(min(max(col_f, 0.0), cols - 1))
                    occ = occ or occupied[row, col]
                    unseen = unseen or not visible[row, col]
                else:
                    occ = True
                    unseen = True
            out_occ[k] = occ
            out_unseen[k] = unseen


def _crop_numpy(
    occupied: np.ndarray, visible: np.ndarray, base_col: float, base_row: float, inv_res: float,
    c: float, s: float, lx: np.ndarray, ly: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    rows, cols = occupied.shape
    col_f = base_col + (lx * c - ly * s) * inv_res
    row_f = base_row + (lx * s + ly * c) * inv_res
    inside = (col_f >= 0.0) & (col_f < cols) & (row_f >= 0.0) & (row_f < rows)
    flat = np.clip(row_f, 0, rows - 1).astype(np.intp) * cols + np.clip(col_f, 0, cols - 1).astype(np.intp)
    occ = (np.take(occupied.ravel(), flat) | ~inside).reshape(-1, 4).max(axis=1)
    unseen = (~np.take(visible.ravel(), flat) | ~inside).reshape(-1, 4).max(axis=1)
    return occ, unseen


def crop_cells(
    occupied: np.ndarray,
    visible: np.ndarray,
    base_col: float,
    base_row: float,
    inv_res: float,
    cos_theta: float,
    sin_theta: float,
    lattice_x_R: np.ndarray,
    lattice_y_R: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Per crop cell, whether any of its four sub-samples is occupied, and whether any is unseen.

    Args:
        occupied: ``(rows, cols)`` bool known static map.
        visible: ``(rows, cols)`` bool visibility grid.
        base_col: the robot's column in fractional cells, ``(x - origin_x) / res``.
        base_row: the robot's row in fractional cells, ``(y - origin_y) / res``.
        inv_res: ``1 / resolution`` [1/m].
        cos_theta: cosine of the robot's heading.
        sin_theta: sine of the robot's heading.
        lattice_x_R: ``(4 K,)`` [m] sub-sample x in the robot frame (four per crop cell, in order).
        lattice_y_R: ``(4 K,)`` [m] sub-sample y in the robot frame.

    Returns:
        ``(K,)`` bool occupied and ``(K,)`` bool unseen; a sub-sample off the map counts as both.
    """
    if numba is None or not pair_kernels.fast():
        return _crop_numpy(occupied, visible, base_col, base_row, inv_res, cos_theta, sin_theta, lattice_x_R, lattice_y_R)
    k = lattice_x_R.size // 4
    out_occ = np.empty(k, dtype=np.bool_)
    out_unseen = np.empty(k, dtype=np.bool_)
    _crop(occupied, visible, base_col, base_row, inv_res, cos_theta, sin_theta, lattice_x_R, lattice_y_R, out_occ, out_unseen)
    return out_occ, out_unseen

"""Compiled loop of ``planner.distilled.policy``: the policy's map crop (same cells as the numpy lookup).

``planner.distilled.policy.features`` samples the known static map and the
visibility grid on a robot-centred lattice, four sub-samples a crop cell, and
keeps per crop cell whether any sub-sample is occupied (or unseen); a sub-sample
outside the map counts as both. In numpy (``planner.distilled.policy.crop_cells_numpy``)
that is about a dozen temporaries of the lattice's size per tick; the loop here
computes each sub-sample's cell with the same float arithmetic in the same order
(so the same cells: ``tests/planner/test_crop_kernel.py`` checks bit-equality)
and writes only the two outputs.
"""

from __future__ import annotations

import numpy as np

from planner.fast.base import numba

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


def crop_cells(
    occupied: np.ndarray, visible: np.ndarray, base_col: float, base_row: float, inv_res: float,
    cos_theta: float, sin_theta: float, lattice_x_R: np.ndarray, lattice_y_R: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """``planner.distilled.policy.crop_cells_numpy`` in one compiled loop (same arguments)."""
    k = lattice_x_R.size // 4
    out_occ = np.empty(k, dtype=np.bool_)
    out_unseen = np.empty(k, dtype=np.bool_)
    _crop(occupied, visible, base_col, base_row, inv_res, cos_theta, sin_theta, lattice_x_R, lattice_y_R, out_occ, out_unseen)
    return out_occ, out_unseen

"""Per-planner caches of the tick: the same structures as computed afresh, found once."""

from __future__ import annotations

import numpy as np

from planner.peek_pass import make_peek_planner
from planner.primitives import Limits


def test_the_shared_prefix_of_free_rows_is_the_subsets_and_is_kept_per_library_and_rows() -> None:
    planner = make_peek_planner()
    params = planner.params
    library = planner._get_library(params, Limits.from_params(params, 2.0))
    subtree = planner._get_subset(library, np.arange(15, 30))
    free = np.array([0, 2, 3, 7, 14])
    got = planner._prefix_of(subtree, free)
    want = subtree.shared_prefix.subset(free)
    assert got.steps == want.steps
    np.testing.assert_array_equal(got.group, want.group)
    np.testing.assert_array_equal(got.representative, want.representative)
    assert planner._prefix_of(subtree, free.copy()) is got  # kept: the same rows again
    other = planner._prefix_of(library, free)  # another library, the same rows: its own structure
    assert other is not got
    np.testing.assert_array_equal(other.group, library.shared_prefix.subset(free).group)
    assert planner._prefix_of(subtree, free[:-1]) is not got

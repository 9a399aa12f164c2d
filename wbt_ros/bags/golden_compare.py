"""Comparing replay rows with a golden file written on another machine.

Why not ``==``: numpy chooses SIMD kernels per CPU (AVX2, AVX-512, ...), which changes the
order of the additions inside a reduction, so the same engine on the same model gives
floats that can differ in the last bit or two between machines.  Bit equality is a
same-machine property only (node == offline replay, kill -9 + restart == uninterrupted run
are still checked with ``==``).

Rule used here:

* discrete fields (index, topic, value, status, reason, recommendation, the published
  flags) and the length of every list compare **exactly**;
* floats compare with ``|a - b| <= ABS_TOL + REL_TOL * |b|``, ``REL_TOL = ABS_TOL = 1e-12``.

Why 1e-12: every value is a probability, a mean/sd on [0, 1] or an expected utility of
order 1, built from a few hundred float64 operations per event over at most ~40 events.
Re-ordered sums cost a few ulps (1 ulp of 0.5 is 1.1e-16) per operation, so cross-CPU
differences stay below ~1e-14; 1e-12 leaves two orders of magnitude of headroom for
that, while any real change (a CPD edit, a changed kernel, a different objective) moves
these numbers by far more than 1e-9, which this rule rejects (see the test perturbing a
golden value by 1e-9 and by 1 ulp).  The absolute part covers values near 0, where a
relative bound alone would demand bit equality.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

REL_TOL = 1e-12
ABS_TOL = 1e-12


def values_differ(got: Any, want: Any, path: str = "", rel_tol: float = REL_TOL, abs_tol: float = ABS_TOL) -> list[str]:
    """Every difference between two JSON-like values, as ``path: got != want`` lines."""
    if isinstance(want, bool) or isinstance(got, bool) or isinstance(want, str) or want is None:
        return [] if got == want and type(got) is type(want) else [f"{path}: {got!r} != {want!r}"]
    if isinstance(want, (int, float)) and isinstance(got, (int, float)):
        if isinstance(want, int) and isinstance(got, int):
            return [] if got == want else [f"{path}: {got!r} != {want!r}"]
        if math.isnan(want) or math.isnan(got):
            return [] if math.isnan(want) and math.isnan(got) else [f"{path}: {got!r} != {want!r}"]
        if abs(got - want) <= abs_tol + rel_tol * abs(want):
            return []
        return [f"{path}: {got!r} != {want!r} (differs by {got - want:.3g})"]
    if isinstance(want, Mapping) and isinstance(got, Mapping):
        if set(got) != set(want):
            return [f"{path}: keys {sorted(got)} != {sorted(want)}"]
        return [
            d for k in want for d in values_differ(got[k], want[k], f"{path}.{k}" if path else str(k), rel_tol, abs_tol)
        ]
    if isinstance(want, (list, tuple)) and isinstance(got, (list, tuple)):
        if len(got) != len(want):
            return [f"{path}: {len(got)} items != {len(want)}"]
        return [
            d for i, (g, w) in enumerate(zip(got, want)) for d in values_differ(g, w, f"{path}[{i}]", rel_tol, abs_tol)
        ]
    return [f"{path}: {got!r} != {want!r}"]


def rows_differ(got: Iterable[Mapping[str, Any]], want: Iterable[Mapping[str, Any]]) -> list[str]:
    """Differences between replay rows (dicts keyed by column), exact except for floats."""
    return values_differ(list(got), list(want), "rows")


def goldens_match(got: Mapping[str, Any], want: Mapping[str, Any]) -> bool:
    """Two read golden documents (see ``replay_table.read_golden``) agree under the rule above."""
    return not values_differ(dict(got), dict(want))

"""The inner selections of a nested run, one per outer (repeat, fold), in parallel processes.

Why processes: the 15 outer selections of ``wbt select --nested`` are independent and each is
thousands of small single-threaded numpy fits (BLAS held to one thread), so they scale with
cores, not threads.  Why the result cannot depend on the number of processes: every task carries
its whole input (the outer-training riders' events and the inner settings), each selection
builds its own fit cache (:class:`..estimators.family_tables.FitCache`), nothing is shared or
carried between tasks, and the results are put back in task order; ``processes=1`` runs the same
function in this process (``tests/test_nested_parallel.py`` checks the two agree bit for bit).
"""

from __future__ import annotations

import multiprocessing
import os
import resource
import sys
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

from threadpoolctl import threadpool_limits

from . import cpd_selection as SEL

#: Upper bound of ``--processes`` (more than the 15 default outer selections buys nothing).
MAX_PROCESSES = 64


@dataclass(frozen=True)
class InnerTask:
    """One outer fold's selection: its position, the training riders' events, the settings."""

    repeat: int
    fold: int
    events: Any  # EventArrays of the outer-training riders
    folds: int
    repeats: int
    seed: int
    candidates: Callable | None
    #: the parametric fits' convergence tolerance (``NestedConfig.tol``)
    tol: float = SEL.FIT_TOL


@dataclass(frozen=True)
class InnerResult:
    repeat: int
    fold: int
    #: rule name -> {"section/variable": Candidate}
    choices: dict[str, dict]
    seconds: float
    #: the tolerance the selection reports it ran at (its ``meta["tolerance"]``)
    tolerance: float


def run_task(task: InnerTask, rules: dict[str, Callable]) -> InnerResult:
    """One inner selection and every rule's choices from it (in whichever process runs it)."""
    t0 = time.perf_counter()
    with threadpool_limits(limits=1):
        selection = SEL.select(task.events, task.folds, task.repeats, task.seed, task.candidates, task.tol)
    choices = {rule: choose(selection) for rule, choose in rules.items()}
    seconds = time.perf_counter() - t0
    return InnerResult(task.repeat, task.fold, choices, seconds, selection["meta"]["tolerance"])


def _run_packed(packed: tuple[InnerTask, dict[str, Callable]]) -> InnerResult:
    return run_task(*packed)


def run_all(
    tasks: Sequence[InnerTask], rules: dict[str, Callable], processes: int = 1, progress: bool = False
) -> tuple[list[InnerResult], dict]:
    """Every task's result in task order, and the work's cost: wall and CPU seconds (this process
    and its workers), the processes used and the load average at the end."""
    if not 1 <= processes <= MAX_PROCESSES:
        raise ValueError(f"processes must be in [1, {MAX_PROCESSES}], got {processes}")
    started, cpu0 = time.perf_counter(), cpu_seconds()
    bar = _bar(len(tasks)) if progress else None
    results: list[InnerResult] = []
    if processes == 1 or len(tasks) <= 1:
        for task in tasks:
            results.append(run_task(task, rules))
            _tick(bar, results[-1], progress)
    else:
        ctx = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
        with ProcessPoolExecutor(max_workers=min(processes, len(tasks)), mp_context=ctx) as pool:
            for res in pool.map(_run_packed, [(t, rules) for t in tasks]):
                results.append(res)
                _tick(bar, res, progress)
    if bar is not None:
        bar.close()
    cost = {
        "wall_seconds": round(time.perf_counter() - started, 1),
        "cpu_seconds": round(cpu_seconds() - cpu0, 1),
        "processes": processes,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "cpus": os.cpu_count(),
    }
    return results, cost


def cpu_seconds() -> float:
    """User + system CPU of this process and of its finished children (the pool's workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _bar(total: int):
    try:
        from tqdm import tqdm  # local: the 'fit' extra; without it, one line per selection
    except ImportError:
        return None
    return tqdm(total=total, desc="nested selection", unit="selection", file=sys.stderr)


def _tick(bar, res: InnerResult, progress: bool) -> None:
    if progress and bar is None:
        print(f"nested selection: repeat {res.repeat + 1} fold {res.fold + 1}: {res.seconds:.0f} s", file=sys.stderr)
    if bar is not None:
        bar.set_postfix_str(f"repeat {res.repeat + 1} fold {res.fold + 1}: {res.seconds:.0f} s", refresh=False)
        bar.update(1)

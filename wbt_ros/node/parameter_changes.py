"""Run-time parameter changes: the whole batch is checked, then applied, or refused whole.

Order matters: every value is checked (``parameters.check_value``: type, range, a model or
state file that is a FIFO/device/directory), a new ``model_file`` is read, validated and
compiled, the look-ahead is checked against the model, a new ``state_file`` gets its first snapshot
-- and only then is anything in the node changed.  A refusal is ``SetParametersResult
(successful=False, reason=...)`` with the old values kept (rclpy keeps them when the callback
refuses).  :func:`refuse_on_error` is the callback boundary: whatever else goes wrong (a bug,
a file that fails in a way no check foresaw) becomes a refusal and one bounded ERROR line,
never an exception into rclpy's executor.

Called by both node classes once configured, with the node's :class:`~.tracking.Tracking`
(a new ``model_file`` swaps in a new timeline built by ``tracking.new_timeline`` from the
parameters, and new riders; a new ``state_file`` a new store) and its /diagnostics part (the
period).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar, cast

from rcl_interfaces.msg import SetParametersResult

from ..engine.checkpoint import one_line
from ..engine.kernels import CompiledModel
from ..engine.lookahead import Planning
from ..engine.report_likelihood import ReportLikelihood
from .belief_store import BeliefStore
from .diagnostics import DiagnosticsOutput
from .parameters import PLANNING_PARAMETERS, SPEC_BY_NAME, SPECS, check_value, planning_from
from .rider_path import RiderLink
from .startup import load_compiled
from .tracking import Tracking, new_timeline, new_tracker

__all__ = ["apply_parameter_changes", "fail_on_error", "load_compiled", "refuse_on_error"]

#: The parameters of the timeline's rules, in ``Timeline.configure``'s order.
TIMELINE_RULES = ("reorder_window_s", "decision_timeout_s", "max_other_agents", "max_future_s")

Callback = TypeVar("Callback", bound=Callable[..., Any])


def refuse_on_error(callback: Callback) -> Callback:
    """Wrap a parameter callback: any exception -> ``successful=False`` and one ERROR line."""

    @functools.wraps(callback)
    def guarded(node: Any, params: list[Any]) -> SetParametersResult:
        try:
            return callback(node, params)
        except Exception as exc:  # noqa: BLE001 -- the callback boundary: nothing escapes into rclpy
            names = ", ".join(sorted(getattr(p, "name", "?") for p in params))[:200]
            reason = f"not changed: internal error while setting {names} ({one_line(exc)})"
            node.get_logger().error(f"parameters {reason}")
            return SetParametersResult(successful=False, reason=reason)

    return cast(Callback, guarded)


def fail_on_error(callback: Callback) -> Callback:
    """Wrap a Trigger service callback: any exception -> ``success=False`` and one ERROR line."""

    @functools.wraps(callback)
    def guarded(node: Any, request: Any, response: Any) -> Any:
        try:
            return callback(node, request, response)
        except Exception as exc:  # noqa: BLE001 -- the callback boundary
            response.success = False
            response.message = f"internal error: {one_line(exc)}"
            node.get_logger().error(f"service call failed: {response.message}")
            return response

    return cast(Callback, guarded)


@dataclass
class _Plan:
    """What a checked batch will change (built before anything is)."""

    new_model: CompiledModel | None
    new_path: str | None
    planning: Planning
    new_store: BeliefStore | None


def _refused(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def _prepare(tracking: Tracking, changes: dict[str, Any]) -> _Plan | SetParametersResult:
    """Check the batch and load what it needs; a SetParametersResult is a refusal."""
    for name, value in changes.items():
        if SPEC_BY_NAME[name].read_only:
            return _refused(f"{name} is read-only (set it at start-up)")
        problem = check_value(name, value)
        if problem:
            return _refused(problem)
    state = tracking.state
    new_model, new_path = None, None
    if "model_file" in changes:  # (re)load even for the same path: the file may have been re-fitted
        try:
            loaded = load_compiled(changes["model_file"])
        except Exception as exc:  # noqa: BLE001 -- ModelFileError, or anything compiling it raises
            return _refused(f"model_file not changed: {exc if isinstance(exc, ValueError) else one_line(exc)}")
        new_path = str(Path(changes["model_file"]).expanduser())
        if loaded.fingerprint != state.tracker.population.fingerprint:
            new_model = loaded  # same numbers (fingerprint) keep the belief; new numbers reset it
    planning = state.tracker.planning
    if any(name in changes for name in PLANNING_PARAMETERS):
        planning = planning_from({**_current(tracking, PLANNING_PARAMETERS), **changes})
    new_store = None
    current_state = str(state.store.path) if state.store.path else None
    if "state_file" in changes and (changes["state_file"] or None) != current_state:
        target = changes["state_file"]
        new_store = BeliefStore(target or None, log=tracking.log)  # start_fresh: locked, and new
        problem = new_store.start_fresh(state.timeline) if target else None
        if problem:
            new_store.close()
            return _refused(f"state_file not changed: {problem}")
    return _Plan(new_model, new_path, planning, new_store)


def _current(tracking: Tracking, names: tuple[str, ...]) -> dict[str, Any]:
    return {name: tracking.host.get_parameter(name).value for name in names}


def apply_parameter_changes(
    tracking: Tracking, diagnostics: DiagnosticsOutput, params: list[Any]
) -> SetParametersResult:
    """Validate the whole batch first (:func:`_prepare`); apply only if every change is acceptable."""
    changes = {p.name: p.value for p in params if p.name in SPEC_BY_NAME}
    plan = _prepare(tracking, changes)
    if isinstance(plan, SetParametersResult):
        return plan
    state = tracking.state
    tracker = state.tracker
    objective = changes.get("objective", tracker.objective)
    yield_cost = changes.get("yield_cost", tracker.yield_cost)
    decision_changed = (
        objective != tracker.objective or yield_cost != tracker.yield_cost or plan.planning != tracker.planning
    )
    if plan.new_store is not None:
        old_store, state.store = state.store, plan.new_store
        old_store.close()  # what it has queued is committed (and published) first
    if plan.new_path is not None:
        state.model_path = plan.new_path
    if plan.new_model is not None:
        _swap_model(tracking, plan.new_model, {**_current(tracking, tuple(s.name for s in SPECS)), **changes})
    elif decision_changed:
        tracker.set_decision(objective, yield_cost)
        tracker.set_planning(plan.planning)
    _apply_settings(tracking, diagnostics, changes)
    if plan.new_model is not None or decision_changed:
        tracking.publish(belief_changed=plan.new_model is not None, recommendation_due=True)
    return SetParametersResult(successful=True)


def _swap_model(tracking: Tracking, model: CompiledModel, values: dict[str, Any]) -> None:
    """A new ``model_file`` with new numbers: a new timeline at its prior (the clock's horizon
    kept: older stamps stay too old), new riders (their counts are the model's), a snapshot."""
    state = tracking.state
    old, riders = state.timeline, state.riders
    if riders is not None:
        riders.close()
        riders = RiderLink(values, model, riders.report, riders.log)
    timeline = new_timeline(values, new_tracker(values, model), riders)
    timeline.horizon_ns = old.horizon_ns
    state.timeline, state.riders = timeline, riders
    state.save()
    tracking.logger.info(
        f"model_file: now {state.model_path} (fingerprint {model.fingerprint[:12]}); belief reset to its prior"
    )


def _apply_settings(tracking: Tracking, diagnostics: DiagnosticsOutput, changes: dict[str, Any]) -> None:
    """The changes that need no check beyond their value's (likelihood, windows, throttles, timer)."""
    state = tracking.state
    if "report_sd_bins" in changes:
        state.tracker.set_report_likelihood(ReportLikelihood(changes["report_sd_bins"]))
    if set(TIMELINE_RULES) & set(changes):
        rules = {**_current(tracking, TIMELINE_RULES), **changes}
        state.timeline.configure(*(rules[name] for name in TIMELINE_RULES))
    if "rider_id" in changes:
        tracking.inputs.default_rider = changes["rider_id"]
    if "warn_throttle_s" in changes:
        tracking.inputs.report.warn_throttle_s = changes["warn_throttle_s"]
    if "diagnostics_period_s" in changes:
        diagnostics.set_period(changes["diagnostics_period_s"])

"""Run-time parameter changes: the whole batch is checked, then applied, or refused whole.

Order matters: every value is checked (``parameters.check_value``: type, range, a model or
state file that is a FIFO/device/directory), a new ``model_file`` is read, validated and
compiled, the look-ahead is checked against the model, a new ``state_file`` gets its first snapshot
-- and only then is anything in the node changed.  A refusal is ``SetParametersResult
(successful=False, reason=...)`` with the old values kept (rclpy keeps them when the callback
refuses).  :func:`refuse_on_error` is the callback boundary: whatever else goes wrong (a bug,
a file that fails in a way no check foresaw) becomes a refusal and one bounded ERROR line,
never an exception into rclpy's executor.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import SetParametersResult

from ..engine.checkpoint import one_line
from ..engine.kernels import CompiledModel
from ..engine.lookahead import Planning
from ..engine.report_likelihood import ReportLikelihood
from ..engine.timeline import Timeline
from ..engine.tracker import BeliefTracker
from ..model.model_file import load_model
from . import rider_path
from .belief_store import BeliefStore, node_log
from .parameters import PLANNING_PARAMETERS, SPEC_BY_NAME, check_value, planning_from


def load_compiled(path: str) -> CompiledModel:
    """Read, validate and compile a model file (ModelFileError: one line)."""
    return CompiledModel.from_model(load_model(Path(path).expanduser()))


def refuse_on_error(callback):
    """Wrap a parameter callback: any exception -> ``successful=False`` and one ERROR line."""

    @functools.wraps(callback)
    def guarded(node: Any, params: list) -> SetParametersResult:
        try:
            return callback(node, params)
        except Exception as exc:  # noqa: BLE001 -- the callback boundary: nothing escapes into rclpy
            names = ", ".join(sorted(getattr(p, "name", "?") for p in params))[:200]
            reason = f"not changed: internal error while setting {names} ({one_line(exc)})"
            node.get_logger().error(f"parameters {reason}")
            return SetParametersResult(successful=False, reason=reason)

    return guarded


def fail_on_error(callback):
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

    return guarded


@dataclass
class _Plan:
    """What a checked batch will change (built before anything is)."""

    new_model: CompiledModel | None
    new_path: str | None
    planning: Planning
    new_store: BeliefStore | None


def _refused(reason: str) -> SetParametersResult:
    return SetParametersResult(successful=False, reason=reason)


def _prepare(node: Any, changes: dict[str, Any]) -> _Plan | SetParametersResult:
    """Check the batch and load what it needs; a SetParametersResult is a refusal."""
    for name, value in changes.items():
        if SPEC_BY_NAME[name].read_only:
            return _refused(f"{name} is read-only (set it at start-up)")
        problem = check_value(name, value)
        if problem:
            return _refused(problem)
    new_model, new_path = None, None
    if "model_file" in changes:  # (re)load even for the same path: the file may have been re-fitted
        try:
            loaded = load_compiled(changes["model_file"])
        except Exception as exc:  # noqa: BLE001 -- ModelFileError, or anything compiling it raises
            return _refused(f"model_file not changed: {exc if isinstance(exc, ValueError) else one_line(exc)}")
        new_path = str(Path(changes["model_file"]).expanduser())
        if loaded.fingerprint != node.tracker.population.fingerprint:
            new_model = loaded  # same numbers (fingerprint) keep the belief; new numbers reset it
    planning = node.tracker.planning
    if any(name in changes for name in PLANNING_PARAMETERS):
        current = {name: node.get_parameter(name).value for name in PLANNING_PARAMETERS}
        planning = planning_from({**current, **changes})
    new_store = None
    current_state = str(node.store.path) if node.store.path else None
    if "state_file" in changes and (changes["state_file"] or None) != current_state:
        target = changes["state_file"]
        new_store = BeliefStore(target or None, log=node_log(node))  # start_fresh: locked, and new
        problem = new_store.start_fresh(node.timeline) if target else None
        if problem:
            new_store.close()
            return _refused(f"state_file not changed: {problem}")
    return _Plan(new_model, new_path, planning, new_store)


def apply_parameter_changes(node: Any, params: list) -> SetParametersResult:
    """Validate the whole batch first (:func:`_prepare`); apply only if every change is acceptable.

    ``node`` is a configured DecisionNode or DecisionLifecycleNode (its timeline, store and
    tracker exist)."""
    changes = {p.name: p.value for p in params if p.name in SPEC_BY_NAME}
    plan = _prepare(node, changes)
    if isinstance(plan, SetParametersResult):
        return plan
    tracker = node.tracker
    objective = changes.get("objective", tracker.objective)
    yield_cost = changes.get("yield_cost", tracker.yield_cost)
    decision_changed = (
        objective != tracker.objective or yield_cost != tracker.yield_cost or plan.planning != tracker.planning
    )
    if plan.new_store is not None:
        old_store, node.store = node.store, plan.new_store
        old_store.close()  # what it has queued is committed (and published) first
    if plan.new_path is not None:
        node._model_path = plan.new_path
    if plan.new_model is not None:
        old = node.timeline
        node.timeline = Timeline(
            BeliefTracker(plan.new_model, objective, yield_cost, tracker.report_likelihood, plan.planning),
            old.window_ns / 1e9,
            old.timeout_ns / 1e9,
            old.max_agents,
            old.future_ns / 1e9,
        )
        node.timeline.horizon_ns = old.horizon_ns
        rider_path.model_changed(node)
        node._save()
        node.get_logger().info(
            f"model_file: now {node._model_path} (fingerprint "
            f"{plan.new_model.fingerprint[:12]}); belief reset to its prior"
        )
    elif decision_changed:
        tracker.set_decision(objective, yield_cost)
        tracker.set_planning(plan.planning)
    _apply_settings(node, changes)
    if plan.new_model is not None or decision_changed:
        node._publish(belief_changed=plan.new_model is not None, recommendation_due=True)
    return SetParametersResult(successful=True)


def _apply_settings(node: Any, changes: dict[str, Any]) -> None:
    """The changes that need no check beyond their value's (likelihood, windows, throttles, timer)."""
    if "report_sd_bins" in changes:
        node.tracker.set_report_likelihood(ReportLikelihood(changes["report_sd_bins"]))
    if {"reorder_window_s", "decision_timeout_s", "max_other_agents", "max_future_s"} & set(changes):
        tl = node.timeline
        tl.configure(
            changes.get("reorder_window_s", tl.window_ns / 1e9),
            changes.get("decision_timeout_s", tl.timeout_ns / 1e9),
            changes.get("max_other_agents", tl.max_agents),
            changes.get("max_future_s", tl.future_ns / 1e9),
        )
    rider_path.apply_settings(node, changes)
    if "warn_throttle_s" in changes:
        node._warn_throttle_s = changes["warn_throttle_s"]
    if "diagnostics_period_s" in changes:
        node._diag_timer.timer_period_ns = int(changes["diagnostics_period_s"] * 1e9)
        node._diag_timer.reset()

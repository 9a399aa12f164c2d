"""What both node classes do before they track anything: declare and check the parameters,
read the model, and the clocks and QoS profiles their parts are made with.

Shared by :class:`~.decision_node.DecisionNode` (at construction) and
:class:`~.lifecycle_node.DecisionLifecycleNode` (declaration at construction, the rest at
``configure``); every failure is a :class:`StartupError` whose ``str()`` is one line.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile

from .. import contract
from ..engine.checkpoint import one_line
from ..engine.decision import check_objective
from ..engine.kernels import CompiledModel
from ..model.model_file import ModelFileError, load_model
from . import parameter_overrides
from .parameters import ROS_BUILTIN_PARAMETERS, SPEC_BY_NAME, SPECS, ParameterSpec, check_value

READY_PREFIX = contract.READY_MARK


class StartupError(RuntimeError):
    """The node cannot start (bad model file, bad parameter); ``str()`` is one line."""


def input_qos(depth: int) -> QoSProfile:
    """The node's input subscriptions: reliable and **keep-all**, so the node's reader never
    overwrites a message it has not taken (``depth`` is only announced); what a producer's own
    history overwrites first is counted (``input_drops.py``, docs/node.md)."""
    profile = contract.qos_profile(contract.input_qos(depth))
    profile.history = HistoryPolicy.KEEP_ALL
    return profile


def latched_qos() -> QoSProfile:
    return contract.qos_profile(contract.latched_qos())


def stream_qos(depth: int) -> QoSProfile:
    return contract.qos_profile(contract.stream_qos(depth))


def steady_clock() -> Clock:
    """The clock of the node's own timers (diagnostics, advance): they keep running with
    ``use_sim_time`` and no ``/clock`` (a ROS-time timer would never fire)."""
    return Clock(clock_type=ClockType.STEADY_TIME)


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    d = ParameterDescriptor(
        description=spec.description, additional_constraints=spec.constraints, read_only=spec.read_only
    )
    if spec.float_range is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=spec.float_range[0], to_value=spec.float_range[1], step=0.0)
        ]
    if spec.int_range is not None:
        d.integer_range = [IntegerRange(from_value=spec.int_range[0], to_value=spec.int_range[1], step=1)]
    return d


def declare_parameters(node: Node) -> dict[str, Any]:
    """Declare every parameter of :data:`.parameters.SPECS` on ``node``; their checked values.
    A given parameter the node does not know is warned about (one line), not refused."""
    values = {}
    for spec in SPECS:
        try:
            param = node.declare_parameter(spec.name, spec.default, descriptor(spec))
        except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
            given = parameter_overrides.given_parameters(node).get(spec.name)
            problem = check_value(spec.name, given.value) if given is not None else None
            raise StartupError(f"parameter {problem or f'{spec.name}: {exc}'}") from None
        problem = check_value(spec.name, param.value)
        if problem:
            raise StartupError(f"parameter {problem}")
        values[spec.name] = param.value
    check_decision(values)
    unknown = sorted(set(parameter_overrides.given_parameters(node)) - set(SPEC_BY_NAME) - set(ROS_BUILTIN_PARAMETERS))
    if unknown:
        node.get_logger().warning(
            f"unknown parameter(s) ignored: {', '.join(unknown)} (known: {', '.join(SPEC_BY_NAME)})"
        )
    return values


def current_values(node: Node) -> dict[str, Any]:
    """The declared parameters' current values (each checked again: the lifecycle's configure)."""
    values = {spec.name: node.get_parameter(spec.name).value for spec in SPECS}
    for name, value in values.items():
        problem = check_value(name, value)
        if problem:
            raise StartupError(f"parameter {problem}")
    return values


def check_decision(values: dict[str, Any]) -> None:
    try:
        check_objective(values["objective"], values["yield_cost"])
    except ValueError as exc:
        raise StartupError(f"parameter {exc}") from None


def load_compiled(path: str) -> CompiledModel:
    """Read, validate and compile a model file (ModelFileError: one line)."""
    return CompiledModel.from_model(load_model(Path(path).expanduser()))


def load_start_model(path: str) -> tuple[str, CompiledModel]:
    """(the expanded path, the compiled model) of ``model_file`` at start-up; StartupError if unusable."""
    model_path = str(Path(path).expanduser())
    try:
        return model_path, load_compiled(model_path)
    except ModelFileError as exc:
        raise StartupError(str(exc)) from None
    except Exception as exc:  # noqa: BLE001 -- e.g. a model that validates but cannot compile
        raise StartupError(f"{model_path}: cannot use this model ({one_line(exc)})") from None

"""Engine outputs -> rclpy messages, and published messages -> plain numbers.

Builders take engine values (``Recommendation``, ``Belief``, ``Summary``; duck-typed on their
attributes) and return ``std_msgs`` messages; readers take any message with the same fields
(rclpy or decoded from MCAP) and return numpy arrays / dicts, checking the labelled layout
(:mod:`msg_adapters.layouts`) so a message of another shape is never misread.
"""

from __future__ import annotations

import array
from typing import Any

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout, String

from wbt_ros import contract
from wbt_ros.model.definition import ACTION_STATES

from .inputs import FLOAT64_ARRAY_TYPE, STRING_TYPE, InvalidMessage, parse_action
from .layouts import BELIEF_DIMS, BELIEF_VARIABLES, EXPECTED_UTILITY_DIMS, SUMMARY_DIMS, SUMMARY_FIELDS, dims_spec

#: Relative output topic -> ROS 2 type name (``/diagnostics`` is absolute, published separately).
OUTPUT_TOPICS: dict[str, str] = {
    contract.RECOMMENDED_ACTION: STRING_TYPE,
    contract.EXPECTED_UTILITY: FLOAT64_ARRAY_TYPE,
    contract.BELIEF: FLOAT64_ARRAY_TYPE,
    contract.SUMMARY: FLOAT64_ARRAY_TYPE,
}

_EU_SPEC = dims_spec(EXPECTED_UTILITY_DIMS)
_BELIEF_SPEC = dims_spec(BELIEF_DIMS)
_SUMMARY_SPEC = dims_spec(SUMMARY_DIMS)


def _layout(spec: list[tuple[str, int, int]]) -> MultiArrayLayout:
    return MultiArrayLayout(
        dim=[MultiArrayDimension(label=label, size=s, stride=st) for label, s, st in spec], data_offset=0
    )


# One layout object per output kind, shared by every message built here (building it per
# message was a third of the node's per-event cost).  Treat ``msg.layout`` as read-only.
_EU_LAYOUT, _BELIEF_LAYOUT, _SUMMARY_LAYOUT = _layout(_EU_SPEC), _layout(_BELIEF_SPEC), _layout(_SUMMARY_SPEC)


def _array_msg(layout: MultiArrayLayout, values: np.ndarray) -> Float64MultiArray:
    msg = Float64MultiArray(layout=layout)
    msg.data = array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return msg


# --- builders: engine -> message -----------------------------------------------------------


def recommended_action_msg(recommendation: Any) -> String:
    """``"yield"`` or ``"unyield"``: the action maximising expected utility."""
    return String(data=ACTION_STATES[int(recommendation.action)])


def expected_utility_msg(recommendation: Any) -> Float64MultiArray:
    """``[EU(unyield), EU(yield)]`` under the node's objective and yielding cost."""
    return _array_msg(_EU_LAYOUT, np.asarray(recommendation.expected_utility))


def belief_values(belief: Any) -> np.ndarray:
    """(3, 6): rows w, t, wO marginals over bins 0.0..1.0 (what the belief topic carries)."""
    return np.stack([np.asarray(belief.w), np.asarray(belief.t), np.asarray(belief.wo)])


def belief_msg(belief: Any) -> Float64MultiArray:
    return _array_msg(_BELIEF_LAYOUT, belief_values(belief))


def summary_values(summary: Any) -> np.ndarray:
    """(7,) in :data:`~msg_adapters.layouts.SUMMARY_FIELDS` order, from an engine Summary."""
    return np.array(
        [
            summary.mean_w,
            summary.sd_w,
            summary.mean_t,
            summary.sd_t,
            summary.mean_wo,
            summary.sd_wo,
            summary.p_intention_yield,
        ],
        dtype=np.float64,
    )


def summary_msg(summary: Any) -> Float64MultiArray:
    return _array_msg(_SUMMARY_LAYOUT, summary_values(summary))


# --- readers: message -> numbers -------------------------------------------------------------


def _read_array(msg: Any, spec: list[tuple[str, int, int]], what: str) -> np.ndarray:
    try:
        dims = list(msg.layout.dim)
        offset = int(msg.layout.data_offset)
        data = np.asarray(msg.data, dtype=np.float64)
    except (AttributeError, TypeError, ValueError) as exc:
        raise InvalidMessage(f"{what}: not a Float64MultiArray ({exc})") from None
    got = [(str(d.label), int(d.size), int(d.stride)) for d in dims]
    if got != spec or offset != 0:
        raise InvalidMessage(f"{what}: layout {got} (offset {offset}), expected {spec} (offset 0)")
    size = spec[0][2]
    if data.shape != (size,):
        raise InvalidMessage(f"{what}: {data.size} values, expected {size}")
    return data.reshape([s for _, s, _ in spec])


def action_from_message(msg: Any) -> int:
    """Action index (0 unyield, 1 yield) of a recommended_action message."""
    return parse_action(msg.data)


def expected_utility_from_message(msg: Any) -> np.ndarray:
    """(2,) ``[EU(unyield), EU(yield)]``."""
    return _read_array(msg, _EU_SPEC, "expected_utility")


def belief_from_message(msg: Any) -> dict[str, np.ndarray]:
    """``{"w": (6,), "t": (6,), "wO": (6,)}`` marginals over bins 0.0..1.0."""
    rows = _read_array(msg, _BELIEF_SPEC, "belief")
    return {name: rows[k].copy() for k, name in enumerate(BELIEF_VARIABLES)}


def summary_from_message(msg: Any) -> dict[str, float]:
    """``{"mean_w": ..., ..., "p_intention_yield": ...}``."""
    values = _read_array(msg, _SUMMARY_SPEC, "summary")
    return {name: float(v) for name, v in zip(SUMMARY_FIELDS, values)}

"""Start a decision node and wait until it is ready: the one start-and-wait of the node tests.

``launch(namespace, **params)`` (a fixture) starts ``wbt-node`` (``python -m wbt_ros.node``, a
process) or, with ``in_process=True``, ``DecisionNode`` on the module's executor, with a probe
in its namespace, and returns ``(node, probe)`` once the node is ready:

1. a process has printed its ready line (:func:`node_ready.wait_ready`: fails at once, with the
   log, if it exits first);
2. the probe and the node have discovered each other (``probe.connected()``);
3. with ``sim=True`` the node runs on ``use_sim_time`` with ``probe.clock`` (a
   :class:`ros_fixtures.SimClock` standing at ``SIM_START_S`` unless ``clock`` is given: one
   clock can outlive a node restart) and has said so in /diagnostics, so nothing the test
   sends is rejected for want of a clock and no window or timeout runs on wall time.

Every step is a predicate with a deadline, never a sleep.  A process is started with
``python_flags`` before ``-m wbt_ros.node`` and ``ros_args`` (e.g. ``("--params-file", path)``)
after its ``--ros-args``; an in-process node takes neither (a ``ValueError``).  The probe is a
:class:`TypedProbe` (``wbt_msgs``) unless ``probe_type`` names another (``ros_fixtures.Probe``
for the std_msgs topics).  At teardown the probes and clocks made here are closed
(``probe.close()`` may come earlier, e.g. before a restart in the same namespace), the processes
killed and the in-process nodes removed.  Import ``launch`` with ``ros`` and ``model_files`` from
here: it needs no other fixture.
"""

from __future__ import annotations

import signal
import threading
import time
import uuid

import pytest
import rclpy

from msg_adapters import typed
from msg_adapters.diagnostics import status_from_message
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, interface_class
from node_ready import START_S, WAIT_S, wait_until
from ros_fixtures import SIM_START_S, NodeProcess, SimClock, in_process_node, model_files, ros  # noqa: F401
from wbt_ros import contract
from wbt_ros.timeline import StampedEvent

#: What /diagnostics says of a node on ``use_sim_time`` once it has a /clock.
SIM_CLOCK = "sim time (/clock)"


class TypedProbe:
    """Publishes InteractionEvents; records Recommendation, BeliefState and our node's diagnostics."""

    def __init__(self, session, namespace: str):
        from wbt_msgs.msg import BeliefState, InteractionEvent, Recommendation  # needs the built wbt_msgs

        self.namespace, self.session, self.clock = namespace, session, None
        self.node = session.add(
            rclpy.create_node(f"tprobe_{uuid.uuid4().hex[:8]}", namespace=namespace, context=session.context)
        )
        self.lock = threading.Lock()
        self.recs: list[dict] = []
        self.states: list[dict] = []
        self.diags: list[dict] = []
        self.node.create_subscription(
            Recommendation, contract.RECOMMENDATION, self._rec, contract.qos_profile(contract.latched_qos(1000))
        )
        self.node.create_subscription(
            BeliefState, contract.BELIEF_STATE, self._state, contract.qos_profile(contract.stream_qos(1000))
        )
        self.node.create_subscription(interface_class(DIAGNOSTIC_ARRAY_TYPE), contract.DIAGNOSTICS, self._diag, 100)
        self.pub = self.node.create_publisher(
            InteractionEvent, contract.EVENTS, contract.qos_profile(contract.input_qos())
        )
        self._closed = False

    def _rec(self, msg):
        with self.lock:
            self.recs.append({**typed.recommendation_from_message(msg), "received_ns": time.time_ns()})

    def _state(self, msg):
        with self.lock:
            self.states.append(typed.belief_state_from_message(msg))

    def _diag(self, msg):
        if msg.status:
            status = status_from_message(msg)
            if status["hardware_id"] == contract.node_path(self.namespace):
                with self.lock:
                    self.diags.append(status)

    def connected(self) -> bool:
        """The node takes our input and its latched Recommendation has arrived."""
        return wait_until(lambda: self.pub.get_subscription_count() > 0 and self.recs, WAIT_S)

    def send(self, se: StampedEvent) -> None:
        self.pub.publish(typed.interaction_event_msg(se))

    def diagnostics_where(self, predicate, timeout=WAIT_S):
        """The latest diagnostics status satisfying ``predicate`` (waiting for one)."""

        def found():
            with self.lock:
                return next((d for d in reversed(self.diags) if predicate(d)), None)

        return wait_until(found, timeout)

    def close(self):
        if not self._closed:
            self._closed = True
            self.session.remove(self.node)


def int_value(diag, key):
    return int(diag["values"][key])


def on_sim_clock(probe) -> bool:
    """Whether the node has said, in /diagnostics, that it runs on the test's /clock."""
    if isinstance(probe, TypedProbe):
        return bool(probe.diagnostics_where(lambda d: d["values"].get("clock") == SIM_CLOCK))
    return bool(probe.wait_diagnostics(lambda d: d["values"].get("clock") == SIM_CLOCK))


def await_ready(probe, node=None, sim: bool = False, timeout: float = START_S) -> None:
    """Steps 1-3 of the module docstring for an already started ``node`` (a ``NodeProcess``, or
    an in-process node: step 1 is then done by its constructor)."""
    log = getattr(node, "log", lambda: "(in process)")
    if hasattr(node, "wait_ready"):
        node.wait_ready(timeout)
    assert probe.connected(), f"probe and node did not discover each other:\n{log()[-4000:]}"
    if sim:
        assert on_sim_clock(probe), f"the node never said it runs on the test's /clock:\n{log()[-4000:]}"


@pytest.fixture
def launch(ros, tmp_path):
    """``launch(namespace, *, in_process=False, sim=False, clock=None, probe_type=TypedProbe,
    python_flags=(), ros_args=(), **params) -> (node, probe)``: the module docstring.  It needs
    only ``ros`` (and ``model_files`` for the tests' models), both importable from here."""
    probes, clocks, processes, nodes = [], [], [], []

    def make(
        namespace, *, in_process=False, sim=False, clock=None, probe_type=None, python_flags=(), ros_args=(), **params
    ):
        if in_process and (python_flags or ros_args):
            raise ValueError("python_flags and ros_args are a node process's: not with in_process=True")
        probe = (probe_type or TypedProbe)(ros, namespace)
        probes.append(probe)
        if sim:
            if clock is None:
                clock = SimClock(ros, SIM_START_S * 1_000_000_000)
                clocks.append(clock)
            probe.clock = clock
            params = {"use_sim_time": True, **params}
        if in_process:
            node = in_process_node(ros, namespace, **params)
            nodes.append(node)
        else:
            log = tmp_path / f"launched_{len(processes)}.log"
            node = NodeProcess(log, namespace, params, python_flags, ros_args)
            processes.append(node)
        await_ready(probe, node, sim)
        return node, probe

    try:
        yield make
    finally:
        for probe in probes:
            probe.close()
        for node in nodes:
            ros.remove(node)
        for process in processes:
            process.stop(signal.SIGKILL)
        for clock in clocks:
            clock.close()

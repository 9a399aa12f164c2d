"""Real-rclpy test fixtures: a fresh Context per test module spinning on a background thread,
a probe node that talks to the decision node over the ROS graph, and helpers to run the node
in-process or as a subprocess.  Everything is cleaned up even when a test fails.

Use from a test module with ``from ros_fixtures import *`` (pytest collects the fixtures).
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time
import traceback
import uuid
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient

from msg_adapters import outputs as out
from msg_adapters.diagnostics import status_from_message
from msg_adapters.inputs import INPUT_TOPICS
from msg_adapters.ros_types import DIAGNOSTIC_ARRAY_TYPE, TRIGGER_TYPE, interface_class
from node_ready import START_S, WAIT_S, wait_ready, wait_until  # noqa: F401 (re-exported)
from wbt_ros import contract
from wbt_ros.engine import BeliefTracker
from wbt_ros.engine.report_likelihood import ReportLikelihood
from wbt_ros.model import load_model, random_model, save_model

REPO_ROOT = Path(__file__).resolve().parents[1]
_names = itertools.count()


def wait_future(future, timeout: float = WAIT_S):
    assert wait_until(future.done, timeout), "service call timed out"
    return future.result()


def unique_namespace(prefix: str = "t") -> str:
    return f"/{prefix}{os.getpid()}_{next(_names)}_{uuid.uuid4().hex[:6]}"


def node_test_params(model_files, **params) -> dict:
    """The first test model and diagnostics every 0.1 s (tests wait on them), then ``params``."""
    return {"model_file": str(model_files[0][0]), "diagnostics_period_s": 0.1, **params}


# --- model files --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def model_files(tmp_path_factory):
    """Two different random (test-only) model files, each with the model read back from it.

    The engine is compared with the model *loaded from the file* the node loads: an in-memory
    random model has other array strides, which may change the last bit of a BLAS sum."""
    root = tmp_path_factory.mktemp("models")
    paths = [
        save_model(random_model(np.random.default_rng(seed)), root / f"model_{k}.yaml")
        for k, seed in enumerate((11, 12))
    ]
    return [(path, load_model(path)) for path in paths]


def engine_for(model, objective="wellbeing", yield_cost=0.0, report_sd_bins=0.5) -> BeliefTracker:
    return BeliefTracker(model, objective, yield_cost, ReportLikelihood(report_sd_bins))


# --- the ROS side ---------------------------------------------------------------------------------


class RosSession:
    """One rclpy Context with a background executor thread."""

    def __init__(self):
        self.context = Context()
        rclpy.init(context=self.context)
        kind = os.environ.get("WBT_TEST_EXECUTOR", "events")
        self.executor = (
            EventsExecutor(context=self.context) if kind == "events" else SingleThreadedExecutor(context=self.context)
        )
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        """Keep spinning whatever a callback raises (one bad callback must not silence the
        rest of the module); the errors are kept in ``self.errors`` and printed."""
        self.errors = []
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except ExternalShutdownException:
                break
            except Exception as exc:  # noqa: BLE001
                if self._stop.is_set() or not self.context.ok():
                    break
                self.errors.append(exc)
                traceback.print_exc()

    def add(self, node):
        self.executor.add_node(node)
        return node

    def remove(self, node):
        self.executor.remove_node(node)
        node.destroy_node()

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)
        self.executor.shutdown(timeout_sec=5)
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def ros():
    session = RosSession()
    try:
        yield session
    finally:
        session.close()


class Probe:
    """A test node wired to one decision node's namespace: publishes inputs, records outputs."""

    def __init__(self, session: RosSession, namespace: str):
        self.session, self.namespace = session, namespace
        self.node = session.add(
            rclpy.create_node(f"probe_{uuid.uuid4().hex[:8]}", namespace=namespace, context=session.context)
        )
        self.lock = threading.Lock()
        self.received: dict[str, list] = {topic: [] for topic in out.OUTPUT_TOPICS}
        self.diagnostics: list[dict] = []
        reliable = contract.qos_profile(contract.stream_qos(1000))
        latched = contract.qos_profile(contract.latched_qos(1000))
        self.subs = {}
        for topic, type_name in out.OUTPUT_TOPICS.items():
            qos = latched if contract.is_latched(topic) else reliable
            self.subs[topic] = self.node.create_subscription(
                interface_class(type_name), topic, lambda msg, t=topic: self._record(t, msg), qos
            )
        self.node.create_subscription(interface_class(DIAGNOSTIC_ARRAY_TYPE), contract.DIAGNOSTICS, self._on_diag, 100)
        self.pubs = {
            topic: self.node.create_publisher(interface_class(type_name), topic, reliable)
            for topic, type_name in INPUT_TOPICS.items()
        }
        self.reset_client = self.node.create_client(
            interface_class(TRIGGER_TYPE), f"{contract.node_path(namespace)}/{contract.RESET_SERVICE_NAME}"
        )
        self.params = AsyncParameterClient(self.node, contract.node_path(namespace))

    def _record(self, topic, msg):
        with self.lock:
            self.received[topic].append(msg)

    def _on_diag(self, msg):
        if not msg.status:  # /diagnostics is shared by every node on the domain
            return
        status = status_from_message(msg)
        if status["hardware_id"] == contract.node_path(self.namespace):
            with self.lock:
                self.diagnostics.append(status)

    def counts(self) -> tuple[int, ...]:
        with self.lock:
            return tuple(len(v) for v in self.received.values())

    def last(self, topic):
        with self.lock:
            return self.received[topic][-1] if self.received[topic] else None

    def settled_counts(self, quiet_s: float = 0.25, timeout: float = WAIT_S) -> tuple[int, ...]:
        """Counts once nothing new has arrived for ``quiet_s`` seconds."""
        deadline = time.monotonic() + timeout
        counts, since = self.counts(), time.monotonic()
        while time.monotonic() < deadline:
            time.sleep(0.02)
            now = self.counts()
            if now != counts:
                counts, since = now, time.monotonic()
            elif time.monotonic() - since >= quiet_s:
                break
        return counts

    def connected(self, timeout: float = WAIT_S) -> bool:
        """Every input has the node as subscriber and every output has it as publisher."""
        return wait_until(
            lambda: (
                all(p.get_subscription_count() > 0 for p in self.pubs.values())
                and all(s.get_publisher_count() > 0 for s in self.subs.values())
            ),
            timeout,
        )

    def send(self, topic: str, value) -> None:
        msg_type = interface_class(INPUT_TOPICS[topic])
        msg = msg_type(data=value) if not isinstance(value, (list, tuple)) else msg_type(data=list(value))
        self.pubs[topic].publish(msg)

    def wait_counts(self, expected: tuple[int, ...], timeout: float = WAIT_S) -> tuple[int, ...]:
        """Wait until every output count reaches ``expected``; return the counts then."""
        wait_until(lambda: all(c >= e for c, e in zip(self.counts(), expected)), timeout)
        return self.counts()

    def wait_diagnostics(self, predicate, timeout: float = WAIT_S):
        """The first diagnostics status received from now on that satisfies ``predicate``."""
        with self.lock:
            start = len(self.diagnostics)

        def found():
            with self.lock:
                return next((d for d in self.diagnostics[start:] if predicate(d)), None)

        return wait_until(found, timeout)

    def set_parameters(self, **values):
        assert self.params.wait_for_services(timeout_sec=WAIT_S)
        params = [Parameter(name, value=value) for name, value in values.items()]
        return wait_future(self.params.set_parameters(params)).results

    def get_parameter(self, name):
        assert self.params.wait_for_services(timeout_sec=WAIT_S)
        return parameter_value_to_python(wait_future(self.params.get_parameters([name])).values[0])

    def reset(self):
        assert self.reset_client.wait_for_service(timeout_sec=WAIT_S)
        return wait_future(self.reset_client.call_async(interface_class(TRIGGER_TYPE).Request()))

    def close(self):
        self.session.remove(self.node)


class SimClock:
    """``/clock`` from the test, for a node with ``use_sim_time``: a clock that stands still until
    the test moves it (``set``/``advance``), so a reorder window or a decision timeout is measured
    on the test's time, never on a loaded machine's.  Republished every 20 ms: the node's ``/clock``
    subscription is best effort with depth 1 (rclpy's TimeSource), so one message may be lost."""

    PERIOD_S = 0.02

    def __init__(self, session: RosSession, start_ns: int):
        from rosgraph_msgs.msg import Clock

        self._msg_type, self.now_ns = Clock, start_ns
        self.session = session
        self.node = session.add(rclpy.create_node(f"sim_clock_{uuid.uuid4().hex[:8]}", context=session.context))
        self.pub = self.node.create_publisher(Clock, "/clock", 10)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.wait(self.PERIOD_S):
            msg = self._msg_type()
            msg.clock.sec, msg.clock.nanosec = divmod(self.now_ns, 1_000_000_000)
            self.pub.publish(msg)

    def set(self, ns: int) -> None:
        self.now_ns = ns

    def advance(self, seconds: float) -> int:
        self.now_ns += int(seconds * 1e9)
        return self.now_ns

    def close(self):
        self._stop.set()
        self._thread.join(timeout=5)
        self.session.remove(self.node)


#: Where a test's sim clock starts (2027-01-15, a plausible wall time), seconds.
SIM_START_S = 1_800_000_000


@pytest.fixture
def probe_factory(ros):
    made = []

    def make(namespace: str) -> Probe:
        probe = Probe(ros, namespace)
        made.append(probe)
        return probe

    try:
        yield make
    finally:
        for probe in made:
            probe.close()


@pytest.fixture
def node_factory(ros):
    """Start ``DecisionNode`` in-process on the module's executor: ``make(namespace, **params)``."""
    made = []

    def make(namespace: str, **params):
        made.append(in_process_node(ros, namespace, **params))
        return made[-1]

    try:
        yield make
    finally:
        for node in made:
            ros.remove(node)


def in_process_node(session: RosSession, namespace: str, **params):
    """``DecisionNode`` on ``session``'s executor (``session.remove`` it when done)."""
    from wbt_ros.node.decision_node import DecisionNode

    overrides = [Parameter(name, value=str(v) if isinstance(v, Path) else v) for name, v in params.items()]
    return session.add(DecisionNode(context=session.context, namespace=namespace, parameter_overrides=overrides))


# --- subprocess nodes --------------------------------------------------------------------------


class NodeProcess:
    """``python -m wbt_ros.node`` in a subprocess; stderr goes to a file for inspection."""

    def __init__(self, log_path: Path, namespace: str, params: dict, python_flags=(), extra_ros_args=()):
        self.log_path = log_path
        args = [
            sys.executable,
            *python_flags,
            "-m",
            "wbt_ros.node",
            "--ros-args",
            "-r",
            f"__ns:={namespace}",
            *extra_ros_args,
        ]
        for name, value in params.items():
            args += ["-p", f"{name}:={value}"]
        self._log = open(log_path, "wb")
        self.started = time.monotonic()
        self.proc = subprocess.Popen(
            args, cwd=REPO_ROOT, stdout=self._log, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"}
        )

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_ready(self, timeout: float = START_S) -> str:
        """The log once the node says ``ready:`` (fails at once if the process exits first)."""
        return wait_ready(self.log, self.proc, timeout)

    def kill9(self):
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=WAIT_S)

    def stop(self, sig=signal.SIGINT) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=WAIT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


@pytest.fixture
def process_factory(tmp_path):
    made = []

    def make(namespace: str, **params) -> NodeProcess:
        node = NodeProcess(tmp_path / f"node_{len(made)}.log", namespace, params)
        made.append(node)
        return node

    try:
        yield make
    finally:
        for node in made:
            node.stop(signal.SIGKILL)


def run_node_cli(*args: str, executable=None, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """Run ``python -m wbt_ros.node ARGS`` (or ``executable ARGS``) to completion (start-up failures)."""
    command = list(executable or [sys.executable, "-m", "wbt_ros.node"])
    return subprocess.run([*command, *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=timeout)

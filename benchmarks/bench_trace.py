#!/usr/bin/env python3
"""Module and package boundaries one typed input crosses from its subscription callback to ``publish``.

    .venv/bin/python benchmarks/bench_trace.py                     # this checkout
    .venv/bin/python benchmarks/bench_trace.py --against ../main   # and ../main's, side by side

A real rclpy ``DecisionNode`` runs in this process on an EventsExecutor (the node's default) spun
by the main thread; a probe node on a context and thread of its own publishes typed
``InteractionEvent``\\ s and subscribes to every output (so every output is built).  After a
warm-up, one input is traced: a ``sys.setprofile`` hook on the executor's thread and, through
``threading.setprofile``, on every thread the node starts (the journal's committer) records
every Python call and return from the entry of the subscription callback to the first call of
rclpy's ``Publisher.publish``.  The node's timers (advance tick, diagnostics) are cancelled
for the trace so only the input's own path runs; the wake-up task the callback schedules does.

A **boundary** is a call or a return whose code's module (package) differs from the previous
project frame's on that thread -- project = ``wbt_ros`` and ``msg_adapters``; the standard
library, numpy and rclpy are transparent, except the final call of ``publish`` (one boundary
into ``rclpy``).  Package = the module's parent (``wbt_ros.engine``, ``wbt_ros.node``,
``msg_adapters``; ``wbt_ros`` for a top-level module such as ``contract``).

Four cases: the same input, an other road user's action after its contributor message, **in
order** (stamped after everything the node holds) and **late** (the node has already applied a
rider report stamped 10 ms after it, so the timeline rewinds and re-applies the report), each
with the journal off and on (``state_file`` set).
Targets (issue 27): <= 12 package boundaries in order, <= 16 late.  ``--against DIR`` runs this
same script in a subprocess with ``DIR`` (another checkout) first on ``sys.path`` and prints
both checkouts side by side; counts do not depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve()
CASES = (("in order", False), ("in order", True), ("late", False), ("late", True))
TARGETS = {"in order": 12, "late": 16}
STEP_NS = 10_000_000


class Trace:
    """The profile hook: armed at the callback's entry, disarmed at the first ``publish``."""

    def __init__(self, root: Path):
        self.prefixes = tuple(str(root / p) + os.sep for p in ("wbt_ros", "msg_adapters"))
        self.root = root
        self.state = "off"  # off -> waiting (for the callback) -> on -> done
        #: the typed input callback: ``InputPath.on_event`` (or ``_on_event`` before the node was built by composition)
        self.callback_names = ("on_event", "_on_event")
        self.names: dict[str, tuple[str, str] | None] = {}
        self.package_of: dict[str, str] = {}
        self.cur: dict[int, str] = {}
        self.modules = self.packages = self.calls = 0
        self.sequence: list[str] = []  # packages visited, each boundary appended (threads marked)
        self.last_thread: int | None = None
        self.module_sequence: list[str] = []  # modules, each module boundary appended

    def _name(self, filename: str) -> tuple[str, str] | None:
        got = self.names.get(filename, False)
        if got is not False:
            return got  # type: ignore[return-value]
        if filename.startswith(self.prefixes):
            parts = list(Path(filename).relative_to(self.root).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            module = ".".join(parts)
            package = module if len(parts) == 1 or Path(filename).name == "__init__.py" else ".".join(parts[:-1])
            got = (module, package)
            self.package_of[module] = package
        else:
            got = None
        self.names[filename] = got
        return got

    def _cross(self, tid: int, src: str, dst: str) -> None:
        self.modules += 1
        self.module_sequence.append(dst)
        if self._package(src) != self._package(dst):
            self.packages += 1
            self._note(tid, self._package(dst))

    def _package(self, module: str) -> str:
        return self.package_of.get(module, module)  # "rclpy": the endpoint

    def _note(self, tid: int, package: str) -> None:
        if tid != self.last_thread and self.last_thread is not None:
            package = f"[{threading.current_thread().name}] {package}"
        self.last_thread = tid
        self.sequence.append(package)

    def hook(self, frame: Any, event: str, arg: Any) -> None:
        if self.state in ("off", "done") or event not in ("call", "return"):
            return
        code = frame.f_code
        name = self._name(code.co_filename)
        tid = threading.get_ident()
        if self.state == "waiting":
            if event != "call" or name is None or code.co_name not in self.callback_names:
                return
            self.state = "on"
            self.cur[tid] = name[0]
            self._note(tid, name[1])
            self.calls = 1
            return
        if event == "call":
            self.calls += 1
        if name is None:
            if event == "call" and code.co_name == "publish" and code.co_filename.endswith("rclpy/publisher.py"):
                src = self.cur.get(tid)
                if src is not None:
                    self._cross(tid, src, "rclpy")
                self.state = "done"
            return
        module = name[0]
        src = self.cur.setdefault(tid, module)
        if event == "call":
            if src != module:
                self._cross(tid, src, module)
            self.cur[tid] = module
            return
        back = frame.f_back  # a return: to the nearest project frame below
        while back is not None and self._name(back.f_code.co_filename) is None:
            back = back.f_back
        if back is None:
            self.cur[tid] = module
            return
        dst = self._name(back.f_code.co_filename)[0]  # type: ignore[index]
        if dst != module:
            self._cross(tid, module, dst)
        self.cur[tid] = dst


def _event(msg_type: Any, stamp_ns: int, kind: int, **fields: Any) -> Any:
    m = msg_type(producer="perception", kind=kind, **fields)
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return m


def run_case(order: str, journal: bool, work: Path) -> dict[str, Any]:
    """Trace one input through a fresh node (journal on or off); the counts and the sequence."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.parameter import Parameter

    import wbt_ros
    from msg_adapters import outputs as out
    from msg_adapters.ros_types import interface_class
    from msg_adapters.typed import INTERACTION_EVENT_TYPE
    from wbt_ros import contract
    from wbt_ros.node.decision_node import DecisionNode
    from wbt_ros.paths import DEFAULT_MODEL

    trace = Trace(Path(wbt_ros.__file__).resolve().parents[1])
    ns = f"/trace{os.getpid()}_{order.replace(' ', '')}_{int(journal)}"
    probe_ctx, node_ctx = Context(), Context()
    rclpy.init(context=probe_ctx)
    rclpy.init(context=node_ctx)
    probe = rclpy.create_node("trace_probe", namespace=ns, context=probe_ctx)
    got: list[str] = []
    for topic, type_name in out.OUTPUT_TOPICS.items():
        qos = contract.latched_qos(1000) if contract.is_latched(topic) else contract.stream_qos(1000)
        probe.create_subscription(
            interface_class(type_name), topic, lambda _m, t=topic: got.append(t), contract.qos_profile(qos)
        )
    event_type = interface_class(INTERACTION_EVENT_TYPE)
    pub = probe.create_publisher(event_type, contract.EVENTS, contract.qos_profile(contract.input_qos(1000)))
    probe_exec = SingleThreadedExecutor(context=probe_ctx)
    probe_exec.add_node(probe)
    stop = threading.Event()
    spinner = threading.Thread(target=lambda: [probe_exec.spin_once(0.02) for _ in iter(stop.is_set, True)])
    spinner.start()  # before threading.setprofile: the probe is not traced
    threading.setprofile(trace.hook)  # the node's own threads (the journal committer) are
    params = {"model_file": str(DEFAULT_MODEL), "reorder_window_s": 2.0, "diagnostics_period_s": 60.0}
    if journal:
        params["state_file"] = str(work / f"state_{order.replace(' ', '')}.json")
    node = DecisionNode(
        context=node_ctx, namespace=ns, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
    )
    executor = EventsExecutor(context=node_ctx)
    executor.add_node(node)
    sys.setprofile(trace.hook)
    try:

        def spin_until(predicate: Any, timeout_s: float = 20.0) -> bool:
            deadline = time.monotonic() + timeout_s
            while not predicate() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.01)
            return bool(predicate())

        spin_until(
            lambda: (
                pub.get_subscription_count() > 0
                and all(p.get_subscription_count() for p in node.publishers if p.topic_name.startswith(ns))
            )
        )
        t0 = time.time_ns()
        warm = [(1, {"contributor": 0}), (2, {"action": 1}), (1, {"contributor": 1}), (4, {"action": 0})] * 3
        warm += [(1, {"contributor": 0})]  # the other road user acts next: the traced input is its action
        for k, (kind, fields) in enumerate(warm):
            pub.publish(_event(event_type, t0 + k * STEP_NS, kind, **fields))
        opened = t0 + (len(warm) - 1) * STEP_NS
        if order == "late":  # applied before the traced input, stamped after it: re-applied
            pub.publish(_event(event_type, opened + 2 * STEP_NS, 5, wellbeing=5.0))
        spin_until(lambda: False, 1.0)  # warm-up applied, journalled and published
        for timer in node.timers:
            timer.cancel()
        spin_until(lambda: False, 0.3)
        before = len(got)
        trace.state = "waiting"
        pub.publish(_event(event_type, opened + STEP_NS, 2, action=1))
        ok = spin_until(lambda: trace.state == "done")
        spin_until(lambda: len(got) > before, 5.0)
    finally:
        sys.setprofile(None)
        threading.setprofile(None)  # type: ignore[arg-type]
        trace.state = "done"
        executor.shutdown()
        node.destroy_node()
        stop.set()
        spinner.join()
        probe.destroy_node()
        rclpy.shutdown(context=node_ctx)
        rclpy.shutdown(context=probe_ctx)
    return {
        "case": order,
        "journal": journal,
        "traced": ok,
        "package_boundaries": trace.packages,
        "module_boundaries": trace.modules,
        "python_calls": trace.calls,
        "sequence": trace.sequence,
        "module_sequence": trace.module_sequence,
        "outputs_received": len(got) - before,
    }


def run_all() -> dict[str, Any]:
    import wbt_ros

    with tempfile.TemporaryDirectory(prefix="wbt_trace_") as work:
        cases = [run_case(order, journal, Path(work)) for order, journal in CASES]
    return {"checkout": str(Path(wbt_ros.__file__).resolve().parents[1]), "cases": cases}


def _child(root: Path) -> dict[str, Any]:
    """This script's figures with ``root``'s wbt_ros and msg_adapters first on the path."""
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep),
    }
    done = subprocess.run(
        [sys.executable, str(HERE), "--child", str(root)], env=env, capture_output=True, text=True, timeout=600
    )
    line = next((x for x in done.stdout.splitlines() if x.startswith("TRACE_JSON ")), None)
    if line is None:
        sys.exit(f"bench_trace: {root}: no figures (exit {done.returncode}): {done.stderr.strip()[-2000:]}")
    return json.loads(line.removeprefix("TRACE_JSON "))


def report(runs: list[dict[str, Any]], modules: bool = False) -> None:
    head = "".join(f"  {Path(r['checkout']).name:>22}" for r in runs)
    print(f"{'case':<22} {'target':>6}{head}")
    print(f"{'':<22} {'':>6}" + "".join(f"  {'pkg / module / calls':>22}" for _ in runs))
    for k, (order, journal) in enumerate(CASES):
        label = f"{order}, journal {'on' if journal else 'off'}"
        cells = ""
        for r in runs:
            c = r["cases"][k]
            cell = f"{c['package_boundaries']} / {c['module_boundaries']} / {c['python_calls']}"
            cells += f"  {cell if c['traced'] else 'not traced':>22}"
        print(f"{label:<22} {'<= ' + str(TARGETS[order]):>6}{cells}")
    for r in runs:
        print(f"\n{r['checkout']}: packages in order of the boundaries crossed")
        for c in r["cases"]:
            label = f"{c['case']}, journal {'on' if c['journal'] else 'off'}"
            print(f"  {label}: " + " > ".join(c["sequence"]))
            if modules:
                print("    modules: " + " > ".join(c["module_sequence"]))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--against", metavar="DIR", help="another checkout: its figures beside this one's")
    p.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    p.add_argument("--modules", action="store_true", help="also print the sequence of modules")
    p.add_argument("--child", metavar="ROOT", help=argparse.SUPPRESS)
    args = p.parse_args()
    os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.child:
        sys.path.insert(0, args.child)
        print("TRACE_JSON " + json.dumps(run_all()), flush=True)
        return 0
    runs = [_child(HERE.parents[1])]
    if args.against:
        runs.append(_child(Path(args.against).resolve()))
    report(runs, args.modules)
    if args.json:
        Path(args.json).write_text(json.dumps(runs, indent=1) + "\n")
    fails = [c for c in runs[0]["cases"] if not c["traced"] or c["package_boundaries"] > TARGETS[c["case"]]]
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())

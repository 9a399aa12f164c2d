"""The ROS 2 node ``wbt_decision_support`` (``wbt-node`` / ``python -m wbt_ros.node``), and
its managed (lifecycle) variant ``wbt-lifecycle-node`` (``python -m wbt_ros.node --lifecycle``).

    wbt-node --ros-args --params-file params/scooter.yaml -r __ns:=/scooter1
    wbt-lifecycle-node --ros-args --params-file params/scooter.yaml -r __ns:=/scooter1

Start-up failures (unreadable parameter file, bad parameter value, bad model file) print one
line ``wbt-node: error: ...`` on stderr and exit with status 1 (2 for usage errors: an unknown
argument or malformed ``--ros-args``), with no traceback.  A parameter file none of whose
sections applies to this node (e.g. a misspelt node name) is used by nobody: the node warns.
Readiness: the latched ``wellbeing_trust/recommended_action`` is published and the log line
``ready: ...`` is written once the node is subscribed and publishing (the lifecycle node: on
``activate``; it starts unconfigured and logs ``unconfigured: ...``; after the ``shutdown``
transition it exits with status 0).
"""

from __future__ import annotations

import gc
import os
import sys
import tempfile
from contextlib import contextmanager
from typing import TYPE_CHECKING, Any

from ..files import FileRefused, read_regular_file
from ..plain_yaml import PlainYAMLError, load_plain_yaml
from ..rcl_errors import rcl_reason
from .params_sections import unmatched_file_warning

if TYPE_CHECKING:  # the node classes need rclpy, imported in main() only
    from .decision_node import DecisionNode
    from .lifecycle_node import DecisionLifecycleNode

PROG = "wbt-node"
LIFECYCLE_PROG = "wbt-lifecycle-node"
USAGE = f"""usage: {PROG} [--ros-args --params-file FILE -p NAME:=VALUE -r __ns:=/NAMESPACE ...]

Runs the wbt_decision_support node: live rider well-being/trust belief and yield/unyield
recommendations. Parameters and topics: see params/scooter.yaml and docs/node.md."""
LIFECYCLE_USAGE = f"""usage: {LIFECYCLE_PROG} [--ros-args --params-file FILE -p NAME:=VALUE -r __ns:=/NAMESPACE ...]

Runs wbt_decision_support as a managed (lifecycle) node: it starts unconfigured; 'configure'
loads the model and restores the checkpoint, 'activate' starts processing and publishing.
Drive it with a lifecycle manager or `wbt node lifecycle NODE configure|activate|...`."""


def _fail(message: str, status: int = 1, prog: str = PROG) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr, flush=True)
    return status


def params_files(args: list[str]) -> list[str]:
    """Paths given with ``--params-file`` inside ``--ros-args`` sections."""
    files, in_ros, i = [], False, 0
    while i < len(args):
        a = args[i]
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a == "--params-file" and i + 1 < len(args):
            files.append(args[i + 1])
            i += 1
        i += 1
    return files


#: Largest parameter file read (bytes; the shipped params/scooter.yaml is 5 kB).  Checked here,
#: before rcl reads the file itself: rcl would block on a FIFO and follows YAML aliases.
MAX_PARAMS_FILE_BYTES = 1 << 20


def read_params_file(path: str) -> tuple[object, str | None]:
    """(document, None), or (None, one line saying why ``path`` cannot be read as plain YAML)."""
    try:
        return load_plain_yaml(read_regular_file(path, MAX_PARAMS_FILE_BYTES).decode("utf-8")), None
    except FileNotFoundError:
        return None, f"parameter file {path}: not found"
    except FileRefused as exc:
        return None, f"parameter file {exc}"
    except PlainYAMLError as exc:
        return None, f"parameter file {path}: {exc}"
    except (OSError, UnicodeDecodeError) as exc:
        reason = " ".join(str(exc).split())[:200]
        return None, f"parameter file {path}: cannot read ({exc.__class__.__name__}: {reason})"


def check_params_file(path: str) -> str | None:
    """One line saying why ``path`` is not a usable ROS parameter file, or None."""
    doc, problem = read_params_file(path)
    if problem:
        return problem
    if not isinstance(doc, dict) or not doc:
        return f"parameter file {path}: expected a mapping of node names to 'ros__parameters'"
    for node, body in doc.items():
        if not isinstance(body, dict) or not isinstance(body.get("ros__parameters"), dict):
            return f"parameter file {path}: entry {str(node)[:80]!r} has no 'ros__parameters' mapping"
    return None


def _warn_unmatched_params_files(node, paths: list[str]) -> None:
    """rcl ignores a section for another node name in silence: say so (names the sections)."""
    for path in paths:
        doc, problem = read_params_file(path)
        if problem or not isinstance(doc, dict):
            continue  # check_params_file has already refused what cannot be read
        warning = unmatched_file_warning(path, doc, node.get_fully_qualified_name())
        if warning:
            node.get_logger().warning(warning)


@contextmanager
def _captured_stderr():
    """Hold back what C libraries write to fd 2 (rcl prints its own errors); yield a reader."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lambda: (tmp.seek(0), tmp.read().decode(errors="replace"))[1]
        finally:
            os.dup2(saved, 2)
            os.close(saved)


def _rcl_reason(exc: Exception) -> str:
    """The one start-up error line for rclpy's refusal of the arguments."""
    return "invalid ROS arguments: " + rcl_reason(exc)


def lifecycle_main(argv: list[str] | None = None) -> int:
    """``wbt-lifecycle-node``: the managed variant (see :mod:`.lifecycle_node`)."""
    return main(argv, lifecycle=True)


def main(argv: list[str] | None = None, lifecycle: bool = False) -> int:
    args = list(sys.argv if argv is None else argv)
    if "--lifecycle" in args[1 : args.index("--ros-args") if "--ros-args" in args else len(args)]:
        args.remove("--lifecycle")
        lifecycle = True
    prog = LIFECYCLE_PROG if lifecycle else PROG
    # rclpy (the 'ros' extra) only here: this package also holds the ROS-free parameter table
    # that offline replay reads, and a lighter install has no rclpy
    try:
        import rclpy  # noqa: F401 -- imported here to say in one line when the 'ros' extra is missing
        from rclpy.utilities import remove_ros_args  # noqa: F401
    except ModuleNotFoundError as exc:
        from ..extras import missing_module_line

        return _fail(missing_module_line(exc) or f"cannot import {exc.name}: {exc}", prog=prog)

    status = _init_rclpy(args, lifecycle, prog)
    if status is not None:
        return status
    return _run(args, lifecycle, prog)


def _init_rclpy(args: list[str], lifecycle: bool, prog: str) -> int | None:
    """Check the parameter files and initialise rclpy with ``args``; the exit status when the
    process must end here (an error, ``--help``), else None."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    from rclpy.utilities import remove_ros_args

    for path in params_files(args):
        problem = check_params_file(path)
        if problem:
            return _fail(problem, prog=prog)
    with _captured_stderr() as held:
        try:  # rclpy raises RCLError / RCLInvalidROSArgsError (RuntimeErrors) for bad arguments
            rest = remove_ros_args(args)[1:]
            failed = None
            if not any(a in ("-h", "--help") for a in rest) and not rest:
                rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)  # see .stop_signals
        except Exception as exc:
            failed = exc
        captured = held()
    if failed is not None:  # a malformed --ros-args is a usage error (2), like an unexpected argument
        usage = type(failed).__name__ in (
            "UnknownROSArgsError",
            "RCLInvalidROSArgsError",
        ) or "parse ROS arguments" in str(failed)
        return _fail(_rcl_reason(failed), 2 if usage else 1, prog)
    if any(a in ("-h", "--help") for a in rest):
        print(LIFECYCLE_USAGE if lifecycle else USAGE)
        return 0
    if rest:
        return _fail(f"unexpected argument {rest[0]!r} (ROS options go after --ros-args; see --help)", 2, prog)
    if captured:
        sys.stderr.write(captured)
    return None


def _run(args: list[str], lifecycle: bool, prog: str) -> int:
    """Create the node, spin it until a stop signal (SIGINT/SIGTERM, see :mod:`.stop_signals`)
    or the lifecycle's 'shutdown', release everything; 1 on a start-up error."""
    from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor

    from .decision_node import DecisionNode, StartupError  # rclpy: see above
    from .stop_signals import StopSignals

    stop = StopSignals().install()
    node: DecisionNode | DecisionLifecycleNode | None = None
    executor: Executor | None = None
    managed: DecisionLifecycleNode | None = None  # the same node when it is the lifecycle one
    try:
        try:
            if lifecycle:
                from .lifecycle_node import DecisionLifecycleNode  # rclpy: see above

                node = managed = DecisionLifecycleNode()
            else:
                node = DecisionNode()
        except StartupError as exc:
            return _fail(str(exc), prog=prog)
        _warn_unmatched_params_files(node, params_files(args))
        gc.freeze()  # start-up objects never need collecting: keeps GC pauses off the event path
        if node.get_parameter("executor").value == "events":
            from rclpy.experimental import EventsExecutor  # rclpy: see above; experimental, only on request

            executor = EventsExecutor()
        else:
            executor = SingleThreadedExecutor()
        executor.add_node(node)
        _spin(executor, managed, stop)
    except ExternalShutdownException:
        pass
    finally:
        _release(node, executor)
        stop.ignore_from_now()
    return 0


def _release(node: Any, executor: Any) -> None:
    """The shutdown order, on the main thread with the context valid (see :mod:`.stop_signals`):
    no callback runs once the node is out of the executor; the EventsExecutor's C++ callback
    manager aborts the process ("Destroying callback manager with callbacks remaining") if it is
    collected still holding the node's callbacks; the node's release commits and publishes what
    the journal queued; the context goes last."""
    import rclpy

    if executor is not None:
        if node is not None:
            executor.remove_node(node)
        executor.shutdown()
    if node is not None:
        node.destroy_node()
    rclpy.try_shutdown()


#: How long the executor runs callbacks back to back before Python's spin loop looks at the stop
#: flag, the context and the lifecycle state (s): what a stop signal waits at most.
SPIN_S = 0.05


def _spin(executor: Any, managed: Any, stop: Any) -> None:
    """The executor's own loop until a stop signal, the context shut down from elsewhere, or the
    managed node finalized: ``spin_until_future_complete`` on a future nothing completes, for
    :data:`SPIN_S` at a time, so Python's loop (and ``rclpy.ok()``) runs 20 times a second, not
    once per callback as with ``spin_once`` -- 6-25 µs of CPU less per message received
    (``benchmarks/bench_receive_floor.py --modes raw,raw_until``, docs/performance.md).  The stop
    signal handler only sets its flag (a handler runs inside whatever Python code the main
    thread is in, a Future's lock holder included: completing a future there could deadlock)."""
    import rclpy
    from rclpy.task import Future

    while stop.requested is None and rclpy.ok():
        try:  # a fresh future each time: SingleThreadedExecutor adds a done callback to it per call
            executor.spin_until_future_complete(Future(), timeout_sec=SPIN_S)
        except Exception:
            # the context shut down by another owner while the executor built its wait set: rclpy
            # raises RCLError ("the given context is not valid"); that is a shutdown, not a fault
            if rclpy.ok():
                raise
            break
        if managed is not None and managed.state_label == "finalized":
            break  # the 'shutdown' transition ends the process

"""Session-wide isolation and the test categories.

Isolation: ROS tests stay on localhost and on a ROS domain of their own, so parallel runs on one
machine never hear each other; under pytest-xdist (``-n N``) every worker gets its own domain,
``1 + (base + worker index) % 101`` with ``base`` drawn once per session from xdist's shared run id
(so the workers of one run are distinct from each other and, with odds 1 in 101 per worker pair,
from another run's).  Set before anything imports rclpy.  Outside xdist a ``ROS_DOMAIN_ID`` already
in the environment is kept.

Categories: every test module is listed in :data:`MODULE_MARKERS` with the markers (registered in
pyproject.toml) its tests get; a test file missing from it stops the run at collection with the line
to add, and tests/test_markers.py checks the entries against what each file does (a file that starts
nodes is ``ros``, one that starts processes ``slow``).  ``pytest -m "not ros and not slow"`` is the
inner loop (docs/contributing.md).  A module needing an optional group ``pytest.importorskip``s it
(so ``pip install .[test]`` alone collects with no errors and skips with a reason); the fit/bags
markers select by extra.
"""

from __future__ import annotations

import hashlib
import os
import random
from pathlib import Path

import pytest

#: ROS domain ids the tests use: 1..101 (0 is the default every other ROS user on the machine is on).
DOMAIN_COUNT = 101


def _worker_domain(run_id: str, worker: str) -> int:
    """A domain per xdist worker (``gw3`` -> index 3), distinct across the workers of one run."""
    base = int(hashlib.sha256(run_id.encode()).hexdigest(), 16) % DOMAIN_COUNT
    index = int(worker[2:]) if worker.startswith("gw") and worker[2:].isdigit() else 0
    return 1 + (base + index) % DOMAIN_COUNT


_WORKER = os.environ.get("PYTEST_XDIST_WORKER")
if _WORKER:  # the controller's domain (inherited) would be every worker's: each takes its own
    os.environ["ROS_DOMAIN_ID"] = str(_worker_domain(os.environ.get("PYTEST_XDIST_TESTRUNUID", ""), _WORKER))
else:
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, DOMAIN_COUNT)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
# Reliable writers' heartbeat every 50 ms, not Fast DDS's 3 s: an acknowledgement waits for one, and
# the tests that send one message at a time wait for each (tests/fixtures/fastdds_heartbeat.xml).
# Fast DDS 2.x reads the first name, 3.x the second; a profile set by the caller is kept.
_PROFILE = str(Path(__file__).with_name("fixtures") / "fastdds_heartbeat.xml")
for _name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE"):
    os.environ.setdefault(_name, _PROFILE)

#: The categories (pyproject.toml's markers): what a test needs beyond numpy/PyYAML/pytest or costs.
#:   ros   starts ROS 2 nodes or talks DDS (in-process or not): needs rclpy and the message packages
#:   bags  needs the MCAP libraries (mcap, mcap-ros2-support, rosbags)
#:   fit   needs the fitting stack (pgmpy, pandas, scipy, scikit-learn, matplotlib)
#:   slow  starts processes (nodes, replays, ros2 launch, kill -9 loops, builds) or takes > ~5 s
CATEGORIES = ("ros", "bags", "fit", "slow")

#: test module (or ``module::test function`` for one test of it) -> its categories; () is plain
#: Python (the engine, files, docs), which is what the inner loop runs.  Every test_*.py is here.
MODULE_MARKERS: dict[str, tuple[str, ...]] = {
    "test_dask_relative_paths": ("fit", "slow"),
    "test_extra_venvs": ("fit", "slow"),
    "test_first_hour": ("slow",),
    "test_mypy_coverage": (),
    "test_nested_parallel": ("fit", "slow"),
    "test_package_imports": (),
    "test_planner_snippet": ("ros", "slow"),
    "test_replay_live_rate": ("ros", "bags", "slow"),
    "test_bags_clock": ("ros", "bags", "slow"),
    "test_bags_interop": ("bags",),
    "test_bags_interop::test_every_scenario_is_a_committed_bag_folder_and_rosbags_decodes_all_their_messages": (
        "slow",
    ),
    "test_bags_interop::test_foxglove_libraries_decode_every_message_of_every_committed_bag": ("slow",),
    "test_bags_live": ("ros", "bags", "slow"),
    "test_bags_mcap_io": ("bags",),
    "test_bags_node_outputs": ("bags",),
    "test_bags_record": ("ros", "bags", "slow"),
    "test_bags_record_qos": ("ros", "bags", "slow"),
    "test_bags_replay": ("bags",),
    "test_bags_replay::test_scenario_check_mode_reports_a_changed_golden_and_writes_nothing": ("slow",),
    "test_bags_replay::test_scenario_tool_regenerates_the_committed_files": ("slow",),
    "test_bags_replay::test_scenario_tool_keeps_a_golden_that_differs_only_in_the_last_bit": ("slow",),
    "test_bags_typed": ("bags",),
    "test_batch": (),
    "test_batch_log": ("fit",),
    "test_checkpoint_files": (),
    "test_cli_commands": (),
    "test_cli_docs": (),
    "test_colcon_package": ("ros", "slow"),
    "test_doc_links": (),
    "test_durable_committer": (),
    "test_durable_state": (),
    "test_durable_state::test_kill_9_at_random_points_never_loses_a_committed_record": ("slow",),
    "test_durable_timeline": (),
    "test_durable_timeline::test_kill_9_at_20_points_of_a_reordered_stream_restarts_bit_identical": ("slow",),
    "test_engine_behaviour": (),
    "test_evaluate": ("fit",),
    "test_evaluate::test_wbt_report_names_its_command_data_and_seed_and_refuses_to_overwrite": ("slow",),
    "test_event_log": ("fit",),
    "test_families": ("fit",),
    "test_logit_family": ("fit",),
    "test_families::test_study_selected_model_beats_the_paper_cpds_held_out": ("slow",),
    "test_families::test_selection_prefers_a_sticky_family_on_sticky_data": ("slow",),
    "test_figures": ("fit",),
    "test_file_properties": (),
    "test_file_properties::test_wbt_model_check_of_a_mutated_model_is_a_summary_or_one_line": ("slow",),
    "test_fit": ("fit",),
    "test_fitting_imports": ("fit",),
    "test_fleet": ("fit", "slow"),
    "test_fold_kernels": ("fit",),
    "test_fold_kernels::test_logistic_of_all_repeats_at_once_matches_repeat_by_repeat_and_is_converged": ("slow",),
    "test_input_files": (),
    "test_installed_wheel": ("slow",),
    "test_kernel_layout": (),
    "test_launch_file": ("ros", "slow"),
    "test_layout_docs": (),
    "test_lookahead": (),
    "test_query_value": (),
    "test_lookahead::test_expectimax_equals_brute_force_over_every_policy_tree": ("slow",),
    "test_markers": (),
    "test_metrics": ("fit",),
    "test_missing_extras": ("slow",),
    "test_model_file": ("fit",),
    "test_model_file::test_exported_networks_read_back_into_pgmpy_with_identical_cpds": ("slow",),
    "test_msg_adapters": ("ros",),
    "test_nested_selection": ("fit",),
    "test_nested_selection::test_wbt_select_nested_writes_json_and_refuses_to_overwrite": ("slow",),
    "test_node_arrival": (),
    "test_node_bounds": ("ros",),
    "test_node_bounds::test_evictions_and_trip_changes_are_logged_throttled": ("slow",),
    "test_node_bounds::test_inputs_accepted_never_goes_negative_after_a_restart_with_a_held_event": ("slow",),
    "test_node_bounds::test_a_checkpoint_stamped_an_hour_ahead_is_quarantined_with_the_reason": ("slow",),
    "test_node_cli": ("ros", "slow"),
    "test_node_state_ownership": ("ros", "slow"),
    "test_belief_store_faults": ("slow",),
    "test_durable_ownership": ("slow",),
    "test_rider_store_busy": (),
    "test_node_rider_store_busy": ("ros", "slow"),
    "test_node_crash": ("ros", "slow"),
    "test_node_files": ("ros",),
    "test_node_inprocess": ("ros",),
    "test_node_queries": ("ros",),
    "test_node_queries::test_a_committed_bag_sent_to_the_node_asks_what_the_engine_says": ("bags",),
    "test_node_journal": ("ros",),
    "test_node_batch_period": ("ros",),
    "test_batch_cuts": (),
    "test_bench_report": (),
    "test_decision_ids": (),
    "test_node_journal::test_an_old_single_file_checkpoint_is_migrated_to_snapshot_and_journal": ("slow",),
    "test_node_journal::test_a_corrupt_journal_is_quarantined_with_one_line_and_the_node_starts_from_the_prior": (
        "slow",
    ),
    "test_node_lifecycle": ("ros", "slow"),
    "test_node_planning": ("ros",),
    "test_node_process": ("ros", "slow"),
    "test_node_rider_journal": ("ros", "slow"),
    "test_node_riders": ("ros",),
    "test_node_riders::test_kill_9_around_the_trip_end_write_loses_at_most_that_trip_and_never_corrupts_the_store": (
        "slow",
    ),
    "test_node_riders::test_kill_9_mid_trip_on_a_riders_model_then_restart_continues_it_exactly": ("slow",),
    "test_node_typed": ("ros", "slow"),
    "test_off_policy": ("fit", "slow"),  # its module fixture (a synthetic study) takes ~10 s
    "test_value_of_asking": ("fit",),
    "test_paper_rule": ("fit",),
    "test_parameter_docs": (),
    "test_paths": (),
    "test_node_stop": ("ros", "slow"),
    "test_node_clocks": ("ros", "slow"),
    "test_pgmpy_equivalence": ("fit",),
    "test_pgmpy_equivalence::test_engine_matches_pgmpy_variable_elimination_after_every_event": ("slow",),
    "test_pgmpy_equivalence::test_shipped_default_model_matches_pgmpy_too": ("slow",),
    "test_private_apis": ("ros", "bags"),
    "test_report_template": ("fit",),
    "test_report_template::test_a_report_without_the_selected_model_leaves_no_trace_of_its_sections": ("slow",),
    "test_rider_cli": ("fit",),
    "test_rider_journal": (),
    "test_rider_report": ("fit",),
    "test_rider_report::test_the_section_is_the_runs_values_and_the_same_bytes_on_a_rerun": ("slow",),
    "test_rider_session": (),
    "test_rider_simulation": (),
    "test_rider_smoothing": (),
    "test_rider_store": (),
    "test_rider_forget": (),
    "test_node_input_drops": ("ros", "slow"),
    "test_node_read_only_state": ("ros", "slow"),
    "test_node_rider_forget": ("ros",),
    "test_node_rider_forget::test_a_trip_end_kept_in_the_journal_is_not_written_after_its_rider_is_forgotten": (
        "slow",
    ),
    "test_rider_study": ("fit",),
    "test_rider_trips": ("bags",),
    "test_shared_helpers": (),
    "test_shipped_policies": ("fit",),
    "test_simulation": ("fit",),
    "test_prompting_simulation": (),
    "test_simulation::test_simulation_equals_exact_enumeration_of_every_history": ("slow",),
    "test_stats": ("fit",),
    "test_structures": ("fit",),
    "test_study_data": ("fit",),
    "test_synthetic": ("fit",),
    "test_timeline": (),
    "test_timeline_batch": (),
    "test_timeline_batch_properties": (),
    "test_timeline_bounds": (),
    "test_timeline_properties": (),
    "test_topic_docs": ("ros",),
    "test_trip_figure": ("fit",),
    "test_upward_imports": (),
}


#: Modules that must not run beside each other under xdist (``--dist loadgroup``): one worker
#: runs a group's modules one after another.  The package builds are CPU-bound for a minute each;
#: the live replays and recordings compare real-time runs against goldens and are the tests most
#: sensitive to a loaded machine, so they never compete with each other.  Every other module is a
#: group of its own (its module-scoped fixtures, e.g. a built wheel or a ROS session, made once).
XDIST_GROUPS = {
    "test_colcon_package": "builds",
    "test_installed_wheel": "builds",
    "test_bags_live": "live",
    "test_bags_clock": "live",
    "test_bags_record_qos": "live",
    "test_bags_record": "live",
}


#: Under xdist these groups are handed out first, in this order (the longest first: summed test time
#: of a full run, benchmarks/suite_timeline.py), so that no worker draws a long group last while the
#: others idle; the rest follow in file order.  .ci/run passes ``--no-loadscope-reorder``: xdist's
#: default hands groups out by their number of tests, which put the builds (12 tests, the longest
#: group) last and kept one worker busy for minutes after the others had finished.
FIRST_GROUPS = (
    "builds",
    "live",
    "test_extra_venvs",
    "test_pgmpy_equivalence",
    "test_evaluate",
    "test_bags_replay",
    "test_lookahead",
    "test_launch_file",
    "test_off_policy",
    "test_durable_timeline",
    "test_file_properties",
    "test_report_template",
    "test_node_cli",
    "test_node_crash",
    "test_fleet",
    "test_rider_store",
)


def missing_entry_message(modules: list[str]) -> str:
    """What a run without a category for ``modules`` says: the fix, in one place."""
    lines = ", ".join(f'"{m}": ("ros", "slow"),' for m in modules)
    return (
        f"tests/conftest.py MODULE_MARKERS has no category for {', '.join(modules)}: add {lines} "
        f"keeping only what applies of {CATEGORIES} (their meaning is above the table; () for plain Python "
        '-- and "slow" for anything that starts a process), so `pytest -m "not ros and not slow"` stays the '
        "fast inner loop"
    )


def pytest_collection_modifyitems(config, items):
    missing = set()
    grouped = config.pluginmanager.hasplugin("xdist")
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if getattr(item, "module", None) else ""
        if not module.startswith("test_"):
            continue
        if module not in MODULE_MARKERS:
            missing.add(module)
            continue
        function = getattr(item, "originalname", item.name)
        for name in (*MODULE_MARKERS[module], *MODULE_MARKERS.get(f"{module}::{function}", ())):
            item.add_marker(getattr(pytest.mark, name))
        if grouped:
            item.add_marker(pytest.mark.xdist_group(XDIST_GROUPS.get(module, module)))
        skipif = item.get_closest_marker("skipif")
        if skipif is not None and "WBT_STUDY_DATA" in str(skipif.kwargs.get("reason", "")):
            item.add_marker(pytest.mark.study)
    if missing:
        raise pytest.UsageError(missing_entry_message(sorted(missing)))
    if _WORKER:  # an xdist worker's collection; stable: a module's tests stay together and in order
        rank = {group: i for i, group in enumerate(FIRST_GROUPS)}

        def first(item):
            module = item.module.__name__.rsplit(".", 1)[-1] if getattr(item, "module", None) else ""
            return rank.get(XDIST_GROUPS.get(module, module), len(rank))

        items.sort(key=first)


#: ``WBT_TEST_TIMELINE=path``: every test's start and end (wall clock, seconds) with its worker, one line
#: each in ``path.<worker>``, for benchmarks/suite_timeline.py (which worker held what, and when).
_TIMELINE = os.environ.get("WBT_TEST_TIMELINE")


if _TIMELINE:
    import time

    @pytest.hookimpl(hookwrapper=True)
    def pytest_runtest_protocol(item, nextitem):
        started = time.time()
        yield
        if _WORKER and not hasattr(item.config, "workerinput"):
            return  # a pytest run inside a test (colcon test), which inherited the worker's environment
        with open(f"{_TIMELINE}.{_WORKER or 'main'}", "a", encoding="utf-8") as out:
            out.write(f"{started:.3f} {time.time():.3f} {item.nodeid}\n")


def _default_sigint_at_start() -> bool:
    """Whether this process started with SIGINT ignored -- what a non-interactive shell gives
    a background job (``.ci/run &``), inherited by every process it starts; put back to
    Python's default here, once per process, so that the tests' SIGINTs reach the processes
    they start (``ros2 launch`` acts on SIGINT only through Python's handler)."""
    import signal

    if signal.getsignal(signal.SIGINT) != signal.SIG_IGN:
        return False
    signal.signal(signal.SIGINT, signal.default_int_handler)
    return True


_SIGINT_WAS_IGNORED = _default_sigint_at_start()


def pytest_terminal_summary(terminalreporter):
    if _SIGINT_WAS_IGNORED:
        terminalreporter.write_line(
            "note: pytest started with SIGINT ignored (a background job of a non-interactive shell?): "
            "the tests put Python's default back for the processes they start (tests/conftest.py)"
        )


_SIGNALS_CLEAN_AFTER = ["(the session's start)"]  # the last test after which SIGINT was as found


def _sigint_problem() -> str | None:
    import signal

    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        return "ignored"
    if signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, []):
        return "blocked"
    return None


def _put_sigint_back(request, when: str, problem: str) -> None:
    import signal
    import warnings

    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    warnings.warn(
        f"SIGINT {problem} {when} {request.node.nodeid} (fine after {_SIGNALS_CLEAN_AFTER[0]}): put back",
        stacklevel=1,
    )


@pytest.fixture(autouse=True)
def _stop_signals_left_as_found(request):
    """Something that leaves this worker's SIGINT ignored or blocked breaks every later ``ros2
    launch`` it starts (an ignored SIGINT survives exec, and Python then installs no handler): put
    back and named in a warning (the CI log's warnings summary) -- "before" a test when a
    fixture of broader scope (or a thread) did it, "during" when the test or its fixtures did."""
    problem = _sigint_problem()
    if problem:
        _put_sigint_back(request, "before", problem)
    yield
    problem = _sigint_problem()
    if problem:
        _put_sigint_back(request, "during", problem)
    else:
        _SIGNALS_CLEAN_AFTER[0] = request.node.nodeid

"""Session-wide isolation: ROS tests use a random domain and stay on localhost, so parallel
runs on one machine never hear each other.  Set before anything imports rclpy.

Markers by extra (registered in pyproject.toml): each module that needs an optional group
``pytest.importorskip``s it at the top (so ``pip install .[test]`` alone collects with no
errors and skips with a reason), and is marked here by name, so ``-m "not ros"`` etc. select.
"""

import os
import random

import pytest

os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")

#: test module -> markers (what it needs beyond numpy/PyYAML/pytest)
MODULE_MARKERS = {
    "test_bags_interop": ("bags",),
    "test_bags_live": ("ros", "bags", "slow"),
    "test_bags_record_qos": ("ros", "bags", "slow"),
    "test_colcon_package": ("ros", "slow"),
    "test_launch_file": ("ros", "slow"),
    "test_node_cli": ("ros", "slow"),
    "test_node_lifecycle": ("ros", "slow"),
    "test_bags_mcap_io": ("bags",),
    "test_bags_replay": ("bags",),
    "test_evaluate": ("fit",),
    "test_fold_kernels": ("fit",),
    "test_event_log": ("fit",),
    "test_figures": ("fit",),
    "test_fit": ("fit",),
    "test_metrics": ("fit",),
    "test_msg_adapters": ("ros",),
    "test_node_inprocess": ("ros",),
    "test_node_state_ownership": ("ros",),
    "test_node_rider_store_busy": ("ros",),
    "test_node_process": ("ros", "slow"),
    "test_node_crash": ("ros", "slow"),
    "test_pgmpy_equivalence": ("fit",),
    "test_stats": ("fit",),
    "test_study_data": ("fit",),
    "test_synthetic": ("fit",),
    "test_batch_log": ("fit",),
    "test_off_policy": ("fit",),
    "test_node_planning": ("ros",),
}


def pytest_collection_modifyitems(config, items):
    for item in items:
        module = item.module.__name__.rsplit(".", 1)[-1] if getattr(item, "module", None) else ""
        for name in MODULE_MARKERS.get(module, ()):
            item.add_marker(getattr(pytest.mark, name))
        skipif = item.get_closest_marker("skipif")
        if skipif is not None and "WBT_STUDY_DATA" in str(skipif.kwargs.get("reason", "")):
            item.add_marker(pytest.mark.study)

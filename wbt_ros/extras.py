"""Which optional extra (``setup.py``'s ``extras_require``) provides which Python module.

A command that needs a module an install lacks ends with one line naming the extra to install
(``wbt replay: error: ... needs the 'ros' extra ...``) instead of a traceback: ``wbt`` and
``wbt-node`` catch the ``ModuleNotFoundError`` and ask :func:`missing_module_line`.  A module
not listed here is a bug or a broken install, and keeps its traceback.
"""

from __future__ import annotations

#: extra -> (what it is, the top-level modules it installs that our code imports)
EXTRA_MODULES: dict[str, tuple[str, tuple[str, ...]]] = {
    "ros": (
        "ROS 2 Jazzy's rclpy and message packages",
        (
            "rclpy",
            "rcl_interfaces",
            "rosgraph_msgs",
            "builtin_interfaces",
            "std_msgs",
            "std_srvs",
            "diagnostic_msgs",
            "lifecycle_msgs",
            "type_description_interfaces",
            "service_msgs",
            "rpyutils",
            "rosidl_parser",
            "rosidl_runtime_py",
        ),
    ),
    "bags": ("the MCAP libraries", ("mcap", "mcap_ros2")),
    "fit": (
        "the fitting and figure libraries",
        ("pgmpy", "pandas", "scipy", "sklearn", "matplotlib", "tqdm", "threadpoolctl"),
    ),
    "interop": ("the independent readers", ("rosbags",)),
    "fleet": ("Dask and Parquet (--dask, wbt filter)", ("dask", "distributed", "pyarrow")),
}
#: top-level module -> extra
MODULE_EXTRA = {module: extra for extra, (_, modules) in EXTRA_MODULES.items() for module in modules}
#: The typed messages are built from interfaces/wbt_msgs, not installed from an extra.
TYPED_MESSAGES_MODULE = "wbt_msgs"


def missing_module_line(exc: ModuleNotFoundError) -> str | None:
    """One line saying which extra provides the missing module, or None if it is none of ours."""
    top = (exc.name or "").partition(".")[0]
    if top == TYPED_MESSAGES_MODULE:
        return (
            "the typed messages (wbt_msgs) are not built in this Python environment; build them "
            "with `wbt build-msgs` (docs/node.md, 'Typed interface') or use the std_msgs topics"
        )
    extra = MODULE_EXTRA.get(top)
    if extra is None:
        return None
    what = EXTRA_MODULES[extra][0]
    return (
        f"this needs the '{extra}' extra ({what}; Python module {top!r} is not installed): "
        f"pip install 'wbt_ros[{extra}]'"
    )

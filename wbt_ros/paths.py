"""Where the shipped files live: the default model and parameter file (``params/``), the
bags with their goldens (``bag_replays/``) and the sources of the ``wbt_msgs`` interface
package (``interfaces/``, which ``wbt build-msgs`` builds).

Installed from a wheel or an sdist, they are package data under ``wbt_ros/shipped/`` (the
build copies the repository's top-level ``params/`` and ``bag_replays/`` there, see
``setup.py``), found with :mod:`importlib.resources`.  In a source tree or an editable
install there is no copy and the repository's own directories are used, so editing
``params/default_model.yaml`` takes effect at once.

``python -m wbt_ros.paths`` prints the directories in use (e.g. to pass the shipped
parameter file to ``wbt-node --ros-args --params-file``).
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

#: the parent of the package: the repository in a source tree or an editable install,
#: ``site-packages`` when installed (where it holds none of the shipped files)
REPO_ROOT = Path(__file__).resolve().parents[1]
SHIPPED_PACKAGE_DIR = "shipped"  # wbt_ros/shipped/<params|bag_replays> in a wheel
STUDY_DATA_ENV = "WBT_STUDY_DATA"


def shipped_dir(name: str) -> Path:
    """``params``, ``bag_replays`` or ``interfaces``: the installed package data if present, else the source tree's."""
    packaged = resources.files("wbt_ros").joinpath(SHIPPED_PACKAGE_DIR, name)
    if packaged.is_dir():
        return Path(str(packaged))  # a regular (unzipped) install: a real directory
    return REPO_ROOT / name


PARAMS_DIR = shipped_dir("params")
DEFAULT_MODEL = PARAMS_DIR / "default_model.yaml"
#: the second shipped model (``wbt select``): better held out, not the default
SELECTED_MODEL = PARAMS_DIR / "selected_model.yaml"
PARAMS_FILE = PARAMS_DIR / "scooter.yaml"
BAG_DIR = shipped_dir("bag_replays")
DEMO_BAG = BAG_DIR / "demo"  # a rosbag2 bag folder
INTERFACES_DIR = shipped_dir("interfaces")  # interfaces/wbt_msgs: package.xml, CMakeLists.txt, msg/


def study_data_dir(explicit: str | os.PathLike | None = None) -> Path | None:
    """``--data`` if given, else ``$WBT_STUDY_DATA``; None when neither is set."""
    value = explicit if explicit is not None else os.environ.get(STUDY_DATA_ENV)
    return Path(value) if value else None


def main() -> int:
    for label, path in (
        ("params", PARAMS_DIR),
        ("default model", DEFAULT_MODEL),
        ("selected model", SELECTED_MODEL),
        ("parameter file", PARAMS_FILE),
        ("bags", BAG_DIR),
        ("demo bag", DEMO_BAG),
        ("wbt_msgs src", INTERFACES_DIR / "wbt_msgs"),
    ):
        print(f"{label + ':':<16}{path}{'' if path.exists() else '  (missing)'}")
    return 0 if DEFAULT_MODEL.exists() and DEMO_BAG.exists() else 1


if __name__ == "__main__":
    raise SystemExit(main())

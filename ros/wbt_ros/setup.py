"""Build script for both pip (``pip install .``, ``bootstrap.py``) and colcon (ament_python).

One script, two places it runs from:

* pip runs it from the repository root (``pyproject.toml`` is there; its in-tree build backend,
  ``ros/pip_backend.py``, is setuptools' own pointed at this file);
* colcon runs it from ``ros/wbt_ros/``, the ROS package folder (``package.xml``, ``setup.cfg``,
  ``resource/``, ``launch/``), where ``wbt_ros``, ``msg_adapters``, ``params`` and ``tests``
  are symlinks to the repository's folders.

The repository root holds neither ``package.xml`` nor ``setup.py``: colcon identifies a folder
with either as a package and stops its crawl there (``catkin_pkg``, which rosdep uses, does the
same for ``package.xml``), which would hide ``ros/wbt_ros`` and ``interfaces/wbt_msgs``.

setuptools resolves ``packages`` and ``data_files`` against the working directory, so the
data files are named relative to whichever of the two it is (``PACKAGE_FOLDER``); the files
read here (version, README, shipped data) are found from this file's real location.

The package metadata lives here, not in ``pyproject.toml``'s ``[project]`` table: colcon's
ament_python build reads ``setup()``'s keyword arguments by running this file, and cannot
read metadata that setuptools takes from ``pyproject.toml`` (it fails on the
``SpecifierSet`` of ``requires-python``).  Packages are listed explicitly because
setuptools' automatic discovery refuses this flat layout under ``colcon build
--symlink-install`` ("Multiple top-level packages discovered").

``data_files`` put what ``ros2 run`` / ``ros2 launch`` look for into the install prefix:
the ament index marker, ``package.xml``, the parameter file, the default model and the
launch file under ``share/wbt_ros/``.  ``setup.cfg`` (beside this file) sends the executables to
``lib/wbt_ros/`` (where ``ros2 run wbt_ros wbt-node`` looks) for colcon builds.

The build hook ships ``params/``, ``bag_replays/`` (bag folders, goldens, catalogue) and
``interfaces/wbt_msgs`` (for ``wbt build-msgs``) as package data: they stay at the top of the
repository (the node's users, colcon and the scenario tool know them there); a wheel -- and a
plain ``colcon build`` -- carries a copy under ``wbt_ros/shipped/`` where ``wbt_ros.paths``
finds it with importlib.resources.  An editable install (and ``colcon build
--symlink-install``) gets no copy and reads the repository's directories instead.
"""

import re
import shutil
from glob import glob
from pathlib import Path

from setuptools import find_packages, setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parents[2]  # the repository root (through colcon's build-folder symlink too)
PACKAGE = "wbt_ros"
#: The ROS package folder, relative to the working directory: "." when colcon runs this file
#: there (or in its build folder, where it symlinks the data files), else ros/wbt_ros.
PACKAGE_FOLDER = Path(".") if Path("package.xml").is_file() else Path("ros", PACKAGE)
#: params/ as seen from there (a symlink in ros/wbt_ros/; an sdist has no symlinks).
PARAMS = PACKAGE_FOLDER / "params" if PACKAGE_FOLDER == Path(".") else Path("params")
VERSION = re.search(r'^__version__ = "([^"]+)"', (HERE / PACKAGE / "__init__.py").read_text(), re.M).group(1)

EXTRAS = {
    # threadpoolctl: imported directly (one BLAS thread per worker/repeat), not only via scikit-learn.
    "fit": [
        "pgmpy>=1.0,<2",
        "pandas>=2",
        "scipy>=1.11",
        "scikit-learn>=1.4",
        "matplotlib>=3.8",
        "tqdm>=4.66",
        "threadpoolctl>=3",
    ],
    # Upper bounds: private APIs in use (rclpy Node._parameter_overrides, rosbags' storage plugins), pinned
    # by tests/test_private_apis.py; raise a bound only after that test passes on the new version.
    "ros": ["ros-jazzy-rclpy[fastrtps]>=7.1,<8", "ros-jazzy-common-interfaces"],
    # bags: mcap + mcap_ros2 read them; rosbags writes them (rosbag2 folder, metadata, types, hashes).
    "bags": ["mcap>=1.1", "mcap-ros2-support>=0.5", "rosbags>=0.11,<0.12"],
    # Independent checks of our packaging: colcon builds the workspace (rosbag2 and ros2cli have no
    # wheels; rosbags, which the bag tests also read the bags with, comes with 'bags').
    "interop": ["colcon-common-extensions"],
    # Fleet scale (wbt_ros/fleet, --dask): Dask's scheduler and Parquet partitions; pandas (the
    # partitions' tables) and threadpoolctl (one BLAS thread per task) so that `wbt filter` and
    # `wbt simulate --dask` run with this extra alone (tests/test_extra_venvs.py).
    "fleet": ["dask[distributed]>=2026.1", "pyarrow>=20", "pandas>=2", "threadpoolctl>=3"],
    # pytest-xdist: .ci/run's workers (-n, one ROS domain each: tests/conftest.py).
    "test": ["pytest>=8", "hypothesis>=6", "pytest-xdist>=3.5"],
    # Lint and type check (.ci/lint, run by .ci/run before the tests); pinned so a release cannot fail CI.
    # The pandas and SciPy stubs (the versions the 'fit' extra installs today) let mypy check the fitting
    # code's DataFrame and SciPy calls instead of treating them as Any; mypy reads them, nothing imports them.
    "dev": [
        "ruff==0.17.7",
        "mypy==2.4.1",
        "types-PyYAML==6.0.12.20261206",
        "pandas-stubs==3.1.2.261202",
        "scipy-stubs==1.17.1.5",
    ],
}
EXTRAS["all"] = sorted({req for reqs in EXTRAS.values() for req in reqs})

#: folder -> glob patterns (relative to it) copied to wbt_ros/shipped/<folder>/, paths kept.
SHIPPED = {
    "params": ("*.yaml",),
    "bag_replays": ("*/metadata.yaml", "*/*.mcap", "*.golden.json", "README.md"),
    # what `wbt build-msgs` builds in a pip user's venv
    "interfaces": ("wbt_msgs/package.xml", "wbt_msgs/CMakeLists.txt", "wbt_msgs/msg/*.msg"),
}


class BuildPyWithShippedData(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for folder, patterns in SHIPPED.items():
            files = sorted({p for pattern in patterns for p in (HERE / folder).glob(pattern)})
            if not files:
                raise SystemExit(f"setup.py: nothing to ship in {HERE / folder}")
            target = Path(self.build_lib) / PACKAGE / "shipped" / folder
            for src in files:
                dst = target / src.relative_to(HERE / folder)
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dst)


setup(
    name=PACKAGE,
    version=VERSION,
    description="Live rider well-being/trust belief and yield/unyield decision support for a "
    "self-driving scooter (ROS 2)",
    long_description=(HERE / "README.md").read_text(encoding="utf-8"),
    long_description_content_type="text/markdown",
    license="Apache-2.0",
    maintainer="wbt_ros developers",
    maintainer_email="dev@wbt.invalid",
    python_requires=">=3.11",
    packages=find_packages(include=["wbt_ros", "wbt_ros.*", "msg_adapters", "msg_adapters.*"]),
    # the report's prose (wbt report), read with importlib.resources like wbt_ros/shipped/
    package_data={"wbt_ros.fitting.report": ["templates/*.md"]},
    install_requires=["numpy>=1.26", "PyYAML>=6"],  # the engine's runtime needs only these two
    extras_require=EXTRAS,
    data_files=[
        ("share/ament_index/resource_index/packages", [str(PACKAGE_FOLDER / "resource" / PACKAGE)]),
        ("share/" + PACKAGE, [str(PACKAGE_FOLDER / "package.xml")]),
        ("share/" + PACKAGE + "/params", sorted(glob(str(PARAMS / "*.yaml")))),
        ("share/" + PACKAGE + "/launch", sorted(glob(str(PACKAGE_FOLDER / "launch" / "*.launch.py")))),
    ],
    cmdclass={"build_py": BuildPyWithShippedData},
    zip_safe=False,
    entry_points={
        "console_scripts": [
            "wbt = wbt_ros.cli:main",
            "wbt-node = wbt_ros.node:main",
            "wbt-lifecycle-node = wbt_ros.node:lifecycle_main",
        ],
    },
)

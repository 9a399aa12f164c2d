"""Build hook only (metadata is in pyproject.toml): ship ``params/`` and ``bag_replays/``.

They stay at the top of the repository (the node's users, colcon and the scenario tool
know them there); a wheel carries a copy under ``wbt_ros/shipped/`` where
``wbt_ros.paths`` finds it with importlib.resources.  An editable install gets no copy and
reads the repository's directories instead.
"""

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
SHIPPED = {"params": ("*.yaml",), "bag_replays": ("*.mcap", "*.golden.json", "README.md")}


class BuildPyWithShippedData(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for folder, patterns in SHIPPED.items():
            files = sorted({p for pattern in patterns for p in (HERE / folder).glob(pattern)})
            if not files:
                raise SystemExit(f"setup.py: nothing to ship in {HERE / folder}")
            target = Path(self.build_lib) / "wbt_ros" / "shipped" / folder
            target.mkdir(parents=True, exist_ok=True)
            for src in files:
                shutil.copyfile(src, target / src.name)


setup(cmdclass={"build_py": BuildPyWithShippedData})

"""pip's build backend for this repository: setuptools' own, running ``ros/wbt_ros/setup.py``.

The build script lives in the ROS package folder, not at the root: colcon identifies any folder
holding a ``setup.py`` (or ``package.xml``) as a package and does not look inside it, which
would hide ``ros/wbt_ros`` and ``interfaces/wbt_msgs`` from a plain ``colcon build``.
``pyproject.toml`` names this module (``backend-path = ["ros"]``); every PEP 517/660 hook is
setuptools', with the setup script's path changed, so ``pip install .``, ``pip install -e .``
and ``python -m build`` behave as with a ``setup.py`` at the root.
"""

from setuptools import build_meta as _setuptools

SETUP_SCRIPT = "ros/wbt_ros/setup.py"


class _Backend(_setuptools._BuildMetaBackend):
    def run_setup(self, setup_script=SETUP_SCRIPT):
        return super().run_setup(setup_script=SETUP_SCRIPT)


_backend = _Backend()
get_requires_for_build_wheel = _backend.get_requires_for_build_wheel
get_requires_for_build_sdist = _backend.get_requires_for_build_sdist
prepare_metadata_for_build_wheel = _backend.prepare_metadata_for_build_wheel
build_wheel = _backend.build_wheel
build_sdist = _backend.build_sdist
get_requires_for_build_editable = _backend.get_requires_for_build_editable
prepare_metadata_for_build_editable = _backend.prepare_metadata_for_build_editable
build_editable = _backend.build_editable

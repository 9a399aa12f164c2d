"""A pytest plugin (``-p import_blocker``) that makes the top-level modules named in
``$WBT_BLOCK_IMPORTS`` (comma-separated) unimportable, as if their extra were not installed:
how tests/test_colcon_package.py checks that the suite collects and skips with a reason when
only what package.xml declares is present."""

from __future__ import annotations

import importlib.abc
import os
import sys

BLOCKED = frozenset(name for name in os.environ.get("WBT_BLOCK_IMPORTS", "").split(",") if name)


class _Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname.split(".", 1)[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {fullname!r} (blocked by import_blocker)", name=fullname)
        return None


if BLOCKED:
    for name in list(sys.modules):
        if name.split(".", 1)[0] in BLOCKED:
            del sys.modules[name]
    sys.meta_path.insert(0, _Blocker())

"""Where the shipped files live (the repository is installed editable by bootstrap.py)."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
PARAMS_DIR = REPO_ROOT / "params"
DEFAULT_MODEL = PARAMS_DIR / "default_model.yaml"
BAG_DIR = REPO_ROOT / "bag_replays"
STUDY_DATA_ENV = "WBT_STUDY_DATA"


def study_data_dir(explicit: str | os.PathLike | None = None) -> Path | None:
    """``--data`` if given, else ``$WBT_STUDY_DATA``; None when neither is set."""
    value = explicit if explicit is not None else os.environ.get(STUDY_DATA_ENV)
    return Path(value) if value else None

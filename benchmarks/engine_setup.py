"""What the engine benchmarks share: the shipped model compiled, a seeded generator, BLAS held
to one thread, and the ``--json`` output.

The scripts run as ``python benchmarks/bench_X.py``, so this folder is on ``sys.path`` and the
repository root is put there too (the package need not be installed).
"""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import AbstractContextManager
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from wbt_ros.engine import CompiledModel  # noqa: E402
from wbt_ros.model import WBTModel, load_model, random_model  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402


def parse_args(p: argparse.ArgumentParser) -> argparse.Namespace:
    """The script's own options plus ``--json OUT`` (where the figures are also written)."""
    p.add_argument("--json", metavar="OUT", help="also write the figures to this JSON file")
    return p.parse_args()


def shipped_model(seed: int = 0) -> tuple[WBTModel, CompiledModel, np.random.Generator]:
    """The shipped fitted model, compiled once, and ``default_rng(seed)`` for the inputs."""
    model = load_model(DEFAULT_MODEL)
    return model, CompiledModel.from_model(model), np.random.default_rng(seed)


def model_or_random(path: str | None, rng: np.random.Generator, script: str) -> tuple[WBTModel, str]:
    """The model at ``path`` (default: the shipped one) and how to name it; without the shipped
    file, a random model from ``rng``.  A ``path`` given but missing ends the script (exit 2)."""
    model_path = Path(path) if path else DEFAULT_MODEL
    if model_path.exists():
        return load_model(model_path), str(model_path)
    if path:
        raise SystemExit(f"{script}: error: {model_path}: not found")
    return random_model(rng), f"random model ({DEFAULT_MODEL.name} not found)"


def one_blas_thread() -> AbstractContextManager:
    """Hold BLAS to one thread while timing (threadpoolctl comes with the 'fit' extra)."""
    from threadpoolctl import threadpool_limits  # the 'fit' extra: only the benchmarks need it

    return threadpool_limits(limits=1)


def write_json(path: str | None, data: Any) -> None:
    if path:
        Path(path).write_text(json.dumps(data, indent=2) + "\n")

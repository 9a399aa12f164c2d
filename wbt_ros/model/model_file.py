"""The versioned model file (YAML): a fitted set of CPDs plus metadata, and its validator.

Why YAML: a deployment engineer diffs and reviews it; every table carries its variable and
parents so it cannot be read the wrong way round.  Loading validates everything and raises
:class:`ModelFileError` with one line naming the file, the CPD and the fault.  What is read is
bounded before it is built: a regular file of at most :data:`MAX_MODEL_FILE_BYTES` (a FIFO or
``/dev/zero`` is refused without reading it), plain YAML (no tags, no aliases, nesting at most
``plain_yaml.MAX_DEPTH``), and each table's nested-list shape checked against its CPD's before
an array is made of it.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..files import FileRefused, read_regular_file, write_atomic  # write_atomic re-exported: result writers use it
from ..plain_yaml import PlainYAMLError, load_plain_yaml
from .definition import ALTERNATIVE_SPECS, SECTIONS, CPDSpec, fixed_cpd, widen_for

#: Version 2 adds, compatibly, CPDs with alternative parents (``ALTERNATIVE_SPECS``) and a
#: ``family`` record per CPD (how the table was made); version 1 files load unchanged, and a
#: model that uses neither is still written as version 1.
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)
KIND = "wbt_ros/model"
COLUMN_TOLERANCE = 1e-6
#: Largest model file read (bytes).  The shipped models are 29 and 35 kB; a model's tables are
#: fixed by the definition, so only metadata can make it larger.
MAX_MODEL_FILE_BYTES = 8 << 20


class ModelFileError(ValueError):
    """A model file or model dictionary is invalid; the message is one readable line."""


@dataclass
class WBTModel:
    """Fitted CPDs in tensor layout ``(card, *parent_cards)``, keyed by section and variable.

    ``cpds["r_dbn"]["w[k]"][w_new, w_prev, al, t_new]`` is ``P(w[k] | w[k-1], al[k], t[k])``.
    Fixed CPDs (alignment, action roots) are not stored; :meth:`tensor` supplies them.
    """

    cpds: dict[str, dict[str, np.ndarray]]
    metadata: dict[str, Any] = field(default_factory=dict)
    #: ``"section/variable"`` -> how that table was made (family, parents used, prior, fitted
    #: parameters); absent for plain count-based tables.  Informative: the table is the model.
    families: dict[str, dict[str, Any]] = field(default_factory=dict)

    def spec(self, section: str, variable: str) -> CPDSpec:
        """The CPD's spec as stored: the definition's, or an alternative (e.g. intention | w, ip)."""
        spec = spec_for(section, variable)
        if not spec.fitted:
            return spec
        shape = np.shape(self.cpds[section][variable])
        for alt in ALTERNATIVE_SPECS.get((section, variable), ()):
            if shape == alt.tensor_shape and shape != spec.tensor_shape:
                return alt
        return spec

    def specs(self, section: str) -> tuple[CPDSpec, ...]:
        return tuple(self.spec(section, s.variable) if s.fitted else s for s in SECTIONS[section])

    @property
    def uses_previous_intention(self) -> bool:
        return "ip[k]" in self.spec("r_dbn", "i[k]").parents

    def tensor(self, section: str, variable: str) -> np.ndarray:
        spec = spec_for(section, variable)
        if not spec.fitted:
            return fixed_cpd(spec)
        return self.cpds[section][variable]

    def wide_tensor(self, section: str, variable: str) -> np.ndarray:
        """A rider transition table in the filter's wide layout (``definition.WIDE_SPECS``; a view,
        the same numbers, constant along the parents its spec lacks)."""
        return widen_for(section, self.tensor(section, variable), self.spec(section, variable))

    def table(self, section: str, variable: str) -> np.ndarray:
        """pgmpy layout: shape (card, prod(parent_cards)), last parent fastest."""
        spec = self.spec(section, variable)
        return self.tensor(section, variable).reshape(spec.table_shape)

    def fingerprint(self) -> str:
        """SHA-256 of the CPD numbers: identifies the model in checkpoints and diagnostics."""
        h = hashlib.sha256()
        for section in SECTIONS:
            for spec in self.specs(section):
                if spec.fitted:
                    h.update(f"{section}/{spec.variable}|{','.join(spec.parents)}".encode())
                    h.update(np.ascontiguousarray(self.cpds[section][spec.variable], dtype="<f8").tobytes())
        return h.hexdigest()

    @property
    def schema_version(self) -> int:
        extended = self.families or any(
            self.spec(sec, s.variable) != s for sec, specs in SECTIONS.items() for s in specs if s.fitted
        )
        return 2 if extended else 1

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"schema_version": self.schema_version, "kind": KIND, "metadata": dict(self.metadata)}
        cpds: dict[str, Any] = {}
        for section in SECTIONS:
            cpds[section] = {}
            for spec in self.specs(section):
                if spec.fitted:
                    entry = {"parents": list(spec.parents), "values": self.table(section, spec.variable).tolist()}
                    family = self.families.get(f"{section}/{spec.variable}")
                    if family:
                        entry["family"] = family
                    cpds[section][spec.variable] = entry
        out["cpds"] = cpds
        return out


def spec_for(section: str, variable: str) -> CPDSpec:
    for spec in SECTIONS[section]:
        if spec.variable == variable:
            return spec
    raise KeyError(f"no CPD {variable} in section {section}")


def nested_shape(values: Any) -> tuple[int, ...]:
    """Shape of a nested list as its first elements say (``[[1, 2], [3, 4]]`` -> (2, 2)).

    Cheap and bounded (one walk down the first elements): the full table is only made into an
    array once this shape is one the CPD allows, so a huge or ragged list is refused unbuilt."""
    shape: list[int] = []
    while isinstance(values, list):
        shape.append(len(values))
        if not values or len(shape) > 8:
            break
        values = values[0]
    return tuple(shape)


def validate_tensor(where: str, spec: CPDSpec, values: Any) -> np.ndarray:
    """Check shape (before building the array), types, finiteness, non-negativity and column sums."""
    allowed = {spec.tensor_shape, spec.table_shape} | ({(spec.card,)} if spec.table_shape[1] == 1 else set())
    shape = nested_shape(values)
    if shape not in allowed:
        raise ModelFileError(
            f"{where}: CPD {spec.variable}: shape {shape}, expected {spec.table_shape} "
            f"(card {spec.card} x parents {list(spec.parents)})"
        )
    try:
        cells = np.asarray(values, dtype=object)  # bounded: the shape above is the CPD's
        if cells.shape != shape or any(isinstance(v, (str, bytes, bool)) for v in cells.ravel()):
            raise TypeError("ragged, or text in a numeric table")
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ModelFileError(f"{where}: CPD {spec.variable}: values are not a numeric table") from None
    if arr.shape == spec.tensor_shape:
        arr = arr.reshape(spec.table_shape)
    if arr.ndim == 1 and spec.table_shape[1] == 1:
        arr = arr.reshape(-1, 1)
    if arr.shape != spec.table_shape:
        raise ModelFileError(
            f"{where}: CPD {spec.variable}: shape {arr.shape}, expected {spec.table_shape} "
            f"(card {spec.card} x parents {list(spec.parents)})"
        )
    if not np.isfinite(arr).all():
        raise ModelFileError(f"{where}: CPD {spec.variable}: contains NaN or infinity")
    if (arr < 0).any():
        raise ModelFileError(f"{where}: CPD {spec.variable}: contains negative probabilities")
    sums = arr.sum(axis=0)
    bad = np.flatnonzero(np.abs(sums - 1.0) > COLUMN_TOLERANCE)
    if bad.size:
        raise ModelFileError(
            f"{where}: CPD {spec.variable}: column {int(bad[0])} sums to {sums[bad[0]]:.9g}, not 1 "
            f"(tolerance {COLUMN_TOLERANCE:g})"
        )
    return arr.reshape(spec.tensor_shape)


def model_from_dict(data: Any, where: str = "<model>") -> WBTModel:
    """Validate a parsed model document and build the model (raises ModelFileError)."""
    version, metadata, sections = _check_header(data, where)
    cpds: dict[str, dict[str, np.ndarray]] = {}
    families: dict[str, dict] = {}
    for section, specs in SECTIONS.items():
        given = sections.get(section)
        if not isinstance(given, Mapping):
            raise ModelFileError(f"{where}: missing section '{section}'")
        expected = {s.variable for s in specs if s.fitted}
        extra = set(given) - expected
        if extra:
            raise ModelFileError(f"{where}: {section}: unknown CPD(s) {_names(extra)} (expected {sorted(expected)})")
        cpds[section] = {}
        for spec in specs:
            if not spec.fitted:
                continue
            table, family = _read_cpd(f"{where}: {section}", section, spec, given.get(spec.variable), version)
            cpds[section][spec.variable] = table
            if family is not None:
                families[f"{section}/{spec.variable}"] = family
    return WBTModel(cpds=cpds, metadata=dict(metadata), families=families)


def _check_header(data: Any, where: str) -> tuple[int, Mapping, Mapping]:
    """The document's kind and schema version, its metadata and its ``cpds`` sections, checked."""
    if not isinstance(data, Mapping):
        raise ModelFileError(f"{where}: not a model file (top level is not a mapping)")
    if data.get("kind") != KIND:
        raise ModelFileError(f"{where}: not a wbt_ros model file (kind is {data.get('kind')!r}, expected {KIND!r})")
    version = data.get("schema_version")
    if version not in READABLE_VERSIONS or isinstance(version, bool):
        raise ModelFileError(
            f"{where}: unsupported schema_version {version!r} (this wbt_ros reads "
            f"{', '.join(map(str, READABLE_VERSIONS))})"
        )
    metadata = data.get("metadata") or {}
    if not isinstance(metadata, Mapping):
        raise ModelFileError(f"{where}: metadata must be a mapping")
    sections = data.get("cpds")
    if not isinstance(sections, Mapping):
        raise ModelFileError(f"{where}: missing 'cpds' mapping")
    unknown = set(sections) - set(SECTIONS)
    if unknown:
        raise ModelFileError(f"{where}: unknown section(s) {_names(unknown)} (expected {list(SECTIONS)})")
    return int(version), metadata, sections


def _read_cpd(loc: str, section: str, spec: Any, entry: Any, version: int) -> tuple[np.ndarray, dict | None]:
    """One CPD entry: its table (parents in one of the allowed orders) and its family record, if any."""
    if not isinstance(entry, Mapping):
        raise ModelFileError(f"{loc}: missing CPD {spec.variable}")
    parents = entry.get("parents", []) or []
    allowed = (spec,) + (ALTERNATIVE_SPECS.get((section, spec.variable), ()) if version >= 2 else ())
    chosen = next((s for s in allowed if isinstance(parents, list) and parents == list(s.parents)), None)
    if chosen is None:
        expected_parents = " or ".join(str(list(s.parents)) for s in allowed)
        shown = parents if isinstance(parents, list) else type(parents).__name__
        raise ModelFileError(
            f"{loc}: CPD {spec.variable}: parents {str(shown)[:200]}, expected {expected_parents} in this order"
        )
    if "values" not in entry:
        raise ModelFileError(f"{loc}: CPD {spec.variable}: missing 'values'")
    table = validate_tensor(loc, chosen, entry["values"])
    if "family" not in entry:
        return table, None
    family = entry["family"]
    used = family.get("parents", []) if isinstance(family, Mapping) else None
    if (
        version < 2
        or not isinstance(family, Mapping)
        or not isinstance(family.get("family"), str)
        or not (isinstance(used, list) and all(isinstance(p, str) for p in used))
    ):
        raise ModelFileError(
            f"{loc}: CPD {spec.variable}: 'family' must be a mapping with a 'family' "
            "name and, if given, a list of 'parents' names (schema_version 2)"
        )
    return table, dict(family)


def _names(keys) -> str:
    """Unknown keys for a reason: any types (a YAML key may be an int), bounded."""
    return str(sorted(str(k)[:40] for k in keys)[:10])


def read_model_text(path: Path) -> str:
    """The file's text, refused (ModelFileError) if it is not a regular UTF-8 file within the bound."""
    try:
        return read_regular_file(path, MAX_MODEL_FILE_BYTES).decode("utf-8")
    except FileNotFoundError:
        raise ModelFileError(f"{path}: model file not found") from None
    except FileRefused as exc:
        raise ModelFileError(f"{exc}: refused as a model file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = " ".join(str(exc).split())[:200]
        raise ModelFileError(f"{path}: cannot read model file ({exc.__class__.__name__}: {reason})") from None


def load_model(path: str | os.PathLike) -> WBTModel:
    """Read and validate a model file; every failure is one ModelFileError line."""
    path = Path(path)
    text = read_model_text(path)
    try:
        data = load_plain_yaml(text)
    except PlainYAMLError as exc:
        raise ModelFileError(f"{path}: {exc}") from None
    try:
        model = model_from_dict(data, where=str(path))
    except ModelFileError:
        raise
    except Exception as exc:  # noqa: BLE001 -- a fault the checks above missed is still one line
        reason = " ".join(str(exc).split())[:200]
        raise ModelFileError(f"{path}: invalid model file ({exc.__class__.__name__}: {reason})") from None
    model.metadata.setdefault("source_file", str(path))
    return model


def save_model(model: WBTModel, path: str | os.PathLike, overwrite: bool = False) -> Path:
    """Write atomically (temp file, fsync, rename); refuse to replace a file unless asked."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise FileExistsError(f"{path}: exists; pass overwrite=True (CLI: --force) to replace it")
    doc = model.to_dict()
    doc["metadata"] = {k: v for k, v in doc["metadata"].items() if k != "source_file"}
    # Metadata must be plain YAML; JSON round-trip turns numpy scalars etc. into plain types.
    doc["metadata"] = json.loads(json.dumps(doc["metadata"], default=str))
    text = (
        "# wbt_ros model file: fitted CPDs, pgmpy layout (rows = states, columns = parent\n"
        "# configurations with the last parent varying fastest). Validate: wbt model check FILE\n"
    )
    text += yaml.dump(doc, Dumper=_PlainDumper, sort_keys=False, default_flow_style=None, width=120)
    write_atomic(path, text)
    return path


class _PlainDumper(yaml.SafeDumper):
    """Writes an object met twice in full instead of as an anchor and alias: the loader refuses aliases."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


def random_model(rng: np.random.Generator, concentration: float = 1.0) -> WBTModel:
    """Random valid CPDs (Dirichlet columns).  For tests and benchmarks only, never a default."""
    cpds: dict[str, dict[str, np.ndarray]] = {}
    for section, specs in SECTIONS.items():
        cpds[section] = {}
        for spec in specs:
            if spec.fitted:
                rows, cols = spec.table_shape
                table = rng.dirichlet(np.full(rows, concentration), size=cols).T
                cpds[section][spec.variable] = table.reshape(spec.tensor_shape)
    return WBTModel(cpds=cpds, metadata={"origin": "random (tests only)"})

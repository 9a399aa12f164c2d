"""Property tests (hypothesis) of the files the node reads (issue 17, item 7): random mutations
of a valid checkpoint either restore or are quarantined with one line, never raise, and never
leave the belief outside its bounds; random mutations of a model file either load or are
refused with one ModelFileError line."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml

hypothesis = pytest.importorskip("hypothesis", reason="hypothesis (the 'test' extra) runs the property tests")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from test_checkpoint_files import document, fresh, model, restore  # noqa: E402, F401
from wbt_ros.model import ModelFileError, load_model, random_model, save_model  # noqa: E402
from wbt_ros.node.belief_store import BeliefStore  # noqa: E402
from wbt_ros.timeline import Timeline  # noqa: E402

#: Any value JSON or plain YAML can hold (NaN and infinities included: json.dumps writes them).
VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=12,
)
SETTINGS = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def _paths(doc, prefix=()):
    """Every path to a value in the document, containers included."""
    yield prefix
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for key, value in items:
        yield from _paths(value, (*prefix, key))


@st.composite
def mutated(draw, doc):
    """``doc`` with 1-3 values replaced by any value, deleted, or nudged (numbers)."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from([p for p in _paths(doc) if p]))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        action, old = draw(st.sampled_from(["replace", "delete", "nudge"])), parent[path[-1]]
        if action == "delete":
            del parent[path[-1]]
        elif action == "nudge" and isinstance(old, (int, float)) and not isinstance(old, bool):
            parent[path[-1]] = old + draw(st.sampled_from([-1, 1, 1e-6, -(2**40), 0.5]))
        else:
            parent[path[-1]] = draw(VALUES)
    return doc


def edited(data, raw: bytes, insertions) -> bytes:
    """``raw`` with 1-4 bytes flipped, deleted, or ``insertions`` inserted."""
    out = bytearray(raw)
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(out) - 1))
        edit = data.draw(st.sampled_from(["flip", "delete", "insert"]))
        if edit == "flip":
            out[at] = data.draw(st.integers(0, 255))
        elif edit == "delete":
            del out[at]
        else:
            out[at:at] = data.draw(insertions)
    return bytes(out)


# --- checkpoints: restore or quarantine, never raise -------------------------------------------


def _restored_or_quarantined(store, tl: Timeline, line: str) -> None:
    assert "\n" not in line and len(line) < 600, line
    assert line.startswith("restored belief") or store.quarantined_to is not None, line
    tr = tl.tracker
    for vec in (tr.belief.wt, tr.belief.wo, *tr.others.values()):
        assert np.isfinite(vec).all() and (vec >= 0).all() and math.isclose(vec.sum(), 1.0, abs_tol=1e-9)
    assert tr.events_processed >= 0 and tl.duplicates >= 0 and tl.reorders >= 0 and tl.too_old >= 0


@SETTINGS
@given(data=st.data())
def test_random_mutations_of_a_checkpoint_restore_or_quarantine_never_raise(data, model, document, tmp_path_factory):
    doc = data.draw(mutated(document))
    _restored_or_quarantined(*restore(model, tmp_path_factory.mktemp("mut"), doc))


@SETTINGS
@given(data=st.data())
def test_random_byte_edits_of_a_checkpoint_restore_or_quarantine_never_raise(data, model, document, tmp_path_factory):
    path = tmp_path_factory.mktemp("bytes") / "belief.json"
    path.write_bytes(edited(data, json.dumps(document).encode(), st.binary(min_size=1, max_size=4)))
    store = BeliefStore(path)
    _restored_or_quarantined(store, *store.restore(lambda: fresh(model)))


# --- model files: load or one line ---------------------------------------------------------------


def _one_line_or_model(path) -> None:
    try:
        model = load_model(path)
    except ModelFileError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc) and len(str(exc)) < 1000
        return
    assert model.fingerprint()  # it loaded: it is a complete, valid model


@pytest.fixture(scope="module")
def model_doc(tmp_path_factory):
    path = save_model(random_model(np.random.default_rng(9)), tmp_path_factory.mktemp("m") / "model.yaml")
    return yaml.safe_load(path.read_text())


@SETTINGS
@given(data=st.data())
def test_random_mutations_of_a_model_document_load_or_are_one_line(data, model_doc, tmp_path_factory):
    target = tmp_path_factory.mktemp("mut") / "model.yaml"
    target.write_text(yaml.safe_dump(data.draw(mutated(model_doc))))
    _one_line_or_model(target)


YAML_TROUBLE = st.sampled_from([b"&a ", b"*a", b"[", b"{", b"!!python/name:os.system ", b"\x00", b"\xff"])


@SETTINGS
@given(data=st.data())
def test_random_byte_edits_of_a_model_file_load_or_are_one_line(data, model_doc, tmp_path_factory):
    target = tmp_path_factory.mktemp("bytes") / "model.yaml"
    target.write_bytes(edited(data, yaml.safe_dump(model_doc).encode(), YAML_TROUBLE))
    _one_line_or_model(target)


@SETTINGS
@given(data=st.data())
def test_wbt_model_check_of_a_mutated_model_is_a_summary_or_one_line(data, model_doc, tmp_path_factory, capsys):
    """The summary printer walks what the loader accepted (families, metadata): never a traceback."""
    from wbt_ros.cli import main as wbt

    doc = copy.deepcopy(model_doc)
    doc["schema_version"] = 2
    entry = doc["cpds"]["r_dbn"]["w[k]"]
    entry["family"] = {"family": "dirichlet", "parents": data.draw(VALUES)}
    doc["metadata"] = data.draw(st.dictionaries(st.text(max_size=6), VALUES, max_size=3))
    doc = data.draw(mutated(doc))
    target = tmp_path_factory.mktemp("check") / "model.yaml"
    target.write_text(yaml.safe_dump(doc))
    status = wbt(["model", "check", str(target)])
    out, err = capsys.readouterr()
    assert status in (0, 2) and "Traceback" not in out + err
    assert (status == 0 and "OK: valid model file" in out) or len(err.strip().splitlines()) == 1

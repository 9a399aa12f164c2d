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
from wbt_ros.engine.timeline import Timeline  # noqa: E402
from wbt_ros.model import ModelFileError, load_model, random_model, save_model  # noqa: E402
from wbt_ros.node.belief_store import BeliefStore  # noqa: E402

# --- property: random mutations restore or quarantine, never raise ---------------------------------

JSON_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=12,
)


def _paths(doc, prefix=()):
    """Every (path) to a value in the document, containers included."""
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, (*prefix, i))


@st.composite
def mutated(draw, doc):
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(doc) if p]
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        action = draw(st.sampled_from(["replace", "delete", "nudge"]))
        if action == "delete":
            del parent[path[-1]]
        elif (
            action == "nudge" and isinstance(parent[path[-1]], (int, float)) and not isinstance(parent[path[-1]], bool)
        ):
            parent[path[-1]] = parent[path[-1]] + draw(st.sampled_from([-1, 1, 1e-6, -(2**40), 0.5]))
        else:
            parent[path[-1]] = draw(JSON_VALUES)
    return doc


def _check_bounded(tl: Timeline) -> None:
    tr = tl.tracker
    for vec in (tr.belief.wt, tr.belief.wo, *tr.others.values()):
        assert np.isfinite(vec).all() and (vec >= 0).all() and math.isclose(vec.sum(), 1.0, abs_tol=1e-9)
    assert tr.events_processed >= 0 and tl.duplicates >= 0 and tl.reorders >= 0 and tl.too_old >= 0


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_mutations_of_a_checkpoint_restore_or_quarantine_never_raise(data, model, document, tmp_path_factory):
    doc = data.draw(mutated(document))
    tmp_path = tmp_path_factory.mktemp("mut")
    store, tl, line = restore(model, tmp_path, doc)
    assert "\n" not in line and len(line) < 600, line
    assert line.startswith("restored belief") or store.quarantined_to is not None, line
    _check_bounded(tl)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_byte_edits_of_a_checkpoint_restore_or_quarantine_never_raise(data, model, document, tmp_path_factory):
    raw = bytearray(json.dumps(document).encode())
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(raw) - 1))
        op = data.draw(st.sampled_from(["flip", "delete", "insert"]))
        if op == "flip":
            raw[at] = data.draw(st.integers(0, 255))
        elif op == "delete":
            del raw[at]
        else:
            raw[at:at] = data.draw(st.binary(min_size=1, max_size=4))
    tmp_path = tmp_path_factory.mktemp("bytes")
    (tmp_path / "belief.json").write_bytes(bytes(raw))
    store, tl = BeliefStore(tmp_path / "belief.json"), fresh(model)
    line = store.restore(tl)
    assert "\n" not in line and (line.startswith("restored belief") or store.quarantined_to is not None), line
    _check_bounded(tl)


# --- property: random mutations of a model file load or are refused in one line -----------------

YAML_VALUES = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=3),
    max_leaves=10,
)


def _containers(doc, prefix=()):
    yield prefix
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        yield from _containers(v, (*prefix, k))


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


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_mutations_of_a_model_document_load_or_are_one_line(data, model_doc, tmp_path_factory):
    import copy

    doc = copy.deepcopy(model_doc)
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from([p for p in _containers(doc) if p]))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        if data.draw(st.booleans()):
            del parent[path[-1]]
        else:
            parent[path[-1]] = data.draw(YAML_VALUES)
    target = tmp_path_factory.mktemp("mut") / "model.yaml"
    target.write_text(yaml.safe_dump(doc))
    _one_line_or_model(target)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_random_byte_edits_of_a_model_file_load_or_are_one_line(data, model_doc, tmp_path_factory):
    raw = bytearray(yaml.safe_dump(model_doc).encode())
    for _ in range(data.draw(st.integers(1, 4))):
        at = data.draw(st.integers(0, len(raw) - 1))
        edit = data.draw(st.sampled_from(["flip", "delete", "insert"]))
        if edit == "flip":
            raw[at] = data.draw(st.integers(0, 255))
        elif edit == "delete":
            del raw[at]
        else:
            raw[at:at] = data.draw(st.sampled_from([b"&a ", b"*a", b"[", b"{", b"!!python/name:os.system ", b"\x00"]))
    target = tmp_path_factory.mktemp("bytes") / "model.yaml"
    target.write_bytes(bytes(raw))
    _one_line_or_model(target)

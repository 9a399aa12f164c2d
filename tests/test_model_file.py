"""The model file: exact round trip, one-line errors for every fault, no silent overwrite,
and the `wbt model` / `wbt policy` commands and BIF/XMLBIF exports built on it."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
import yaml

from wbt_ros.cli import main as wbt
from wbt_ros.model import ModelFileError, load_model, random_model, save_model
from wbt_ros.model.definition import SECTIONS


@pytest.fixture
def model():
    return random_model(np.random.default_rng(42), concentration=0.7)


@pytest.fixture
def model_path(tmp_path, model):
    return save_model(model, tmp_path / "model.yaml")


def test_save_then_load_reproduces_every_table_bit_for_bit(model, model_path):
    model.metadata["fitted_on"] = "unit test"
    path = save_model(model, model_path.with_name("meta.yaml"))
    loaded = load_model(path)
    for section, specs in SECTIONS.items():
        for spec in specs:
            if spec.fitted:
                a, b = model.cpds[section][spec.variable], loaded.cpds[section][spec.variable]
                assert a.shape == b.shape == spec.tensor_shape
                assert np.array_equal(a, b), (section, spec.variable)
    assert loaded.fingerprint() == model.fingerprint()
    assert loaded.metadata["fitted_on"] == "unit test"


def test_save_refuses_to_overwrite_and_leaves_the_file_alone(model, model_path):
    before = model_path.read_bytes()
    other = random_model(np.random.default_rng(7))
    with pytest.raises(FileExistsError):
        save_model(other, model_path)
    assert model_path.read_bytes() == before
    save_model(other, model_path, overwrite=True)
    assert load_model(model_path).fingerprint() == other.fingerprint()


# --- every fault: ModelFileError, one line, naming the file (and the CPD when it is one) ---


def _doc(path):
    return yaml.safe_load(path.read_text())


def _set_value(doc, section, variable, row, col, value):
    doc["cpds"][section][variable]["values"][row][col] = value


def _negative(doc):  # column still sums to 1: the negativity itself must be caught
    vals = doc["cpds"]["r_dbn"]["w[k]"]["values"]
    vals[0][3] -= 1.0
    vals[1][3] += 1.0


FAULTS = {
    "wrong schema version": (lambda d: d.update(schema_version=99), None, "schema_version"),
    "wrong kind": (lambda d: d.update(kind="something/else"), None, "kind"),
    "missing section": (lambda d: d["cpds"].pop("o_dbn"), "o_dbn", "missing section"),
    "unknown CPD": (
        lambda d: d["cpds"]["r_dbn"].update({"x[k]": {"parents": [], "values": [[1.0]]}}),
        "x[k]",
        "unknown",
    ),
    "missing CPD": (lambda d: d["cpds"]["initial"].pop("wO[k-1]"), "wO[k-1]", "missing"),
    "wrong parents order": (
        lambda d: d["cpds"]["r_dbn"]["t[k]"].update(parents=["aR[k]", "t[k-1]", "al[k]"]),
        "t[k]",
        "in this order",
    ),
    "wrong shape": (lambda d: d["cpds"]["o_dbn"]["t[k]"].update(values=[[1 / 6] * 5] * 6), "t[k]", "shape"),
    "negative": (_negative, "w[k]", "negative"),
    "NaN": (lambda d: _set_value(d, "initial", "w[k-1]", 2, 1, float("nan")), "w[k-1]", "NaN"),
    "column not summing to 1": (lambda d: _set_value(d, "o_dbn", "wO[k]", 0, 4, 0.9), "wO[k]", "sums to"),
}


@pytest.mark.parametrize("fault", list(FAULTS))
def test_each_fault_raises_one_line_naming_file_and_cpd(fault, model_path):
    mutate, cpd, keyword = FAULTS[fault]
    doc = _doc(model_path)
    mutate(doc)
    bad = model_path.with_name(f"bad-{fault.replace(' ', '_')}.yaml")
    bad.write_text(yaml.safe_dump(doc, sort_keys=False))
    with pytest.raises(ModelFileError) as info:
        load_model(bad)
    msg = str(info.value)
    assert "\n" not in msg
    assert str(bad) in msg
    assert keyword in msg  # the intended check fired, not an earlier one
    if cpd is not None:
        assert cpd in msg


def test_file_that_is_not_yaml_gives_one_line_error_with_position(tmp_path):
    bad = tmp_path / "broken.yaml"
    bad.write_text("kind: wbt_ros/model\ncpds: {initial: [unclosed\n")
    with pytest.raises(ModelFileError) as info:
        load_model(bad)
    msg = str(info.value)
    assert "\n" not in msg and str(bad) in msg and "YAML" in msg and "line" in msg


def test_missing_file_gives_one_line_error(tmp_path):
    with pytest.raises(ModelFileError) as info:
        load_model(tmp_path / "nope.yaml")
    assert "\n" not in str(info.value) and "nope.yaml" in str(info.value) and "not found" in str(info.value)


def test_yaml_that_is_not_a_mapping_is_refused(tmp_path):
    bad = tmp_path / "list.yaml"
    bad.write_text("- 1\n- 2\n")
    with pytest.raises(ModelFileError, match="not a model file"):
        load_model(bad)


# --- wbt model check / export -----------------------------------------------------------


def test_model_check_prints_sections_shapes_metadata_and_fingerprint(model, model_path, capsys):
    assert wbt(["model", "check", str(model_path)]) == 0
    out = capsys.readouterr().out
    assert model.fingerprint() in out
    assert "origin: random (tests only)" in out
    for section, specs in SECTIONS.items():
        assert f"[{section}]" in out
        for spec in specs:
            rows, cols = spec.table_shape
            given = f" | {', '.join(spec.parents)}" if spec.parents else ""
            assert re.search(rf"P\({re.escape(spec.variable + given)}\)\s+{rows}x{cols}\b", out), spec
    assert "OK" in out


def test_model_check_on_a_bad_file_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: nope\n")
    assert wbt(["model", "check", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(bad) in err and "Traceback" not in err


@pytest.mark.parametrize("fmt", ["bif", "xmlbif"])
def test_exported_networks_read_back_into_pgmpy_with_identical_cpds(fmt, model, model_path, tmp_path, capsys):
    pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is needed for the export")
    from pgmpy.readwrite import BIFReader, XMLBIFReader

    from wbt_ros.model.pgmpy_export import two_slice_network

    prefix = tmp_path / "exported"
    assert wbt(["model", "export", str(model_path), "--format", fmt, "--out", str(prefix)]) == 0
    ext = "bif" if fmt == "bif" else "xml"
    for section in ("r_dbn", "o_dbn"):
        path = tmp_path / f"exported.{section}.{ext}"
        assert str(path) in capsys.readouterr().out or path.exists()
        reader = BIFReader(str(path)) if fmt == "bif" else XMLBIFReader(str(path))
        read = reader.get_model()
        ours = two_slice_network(model, section)
        assert set(read.nodes()) == set(ours.nodes())
        assert set(read.edges()) == set(ours.edges())
        for cpd in ours.get_cpds():
            back = read.get_cpds(cpd.variable)
            assert back.variables == cpd.variables  # same parent order
            assert np.array_equal(back.get_values(), cpd.get_values()), cpd.variable
            for var in cpd.variables:
                # XMLBIF writers replace non-alphanumerics in state names ("0.2" -> "0_2").
                expected = cpd.state_names[var] if fmt == "bif" else [s.replace(".", "_") for s in cpd.state_names[var]]
                assert back.state_names[var] == expected


def test_export_refuses_existing_outputs_unless_forced(model_path, tmp_path, capsys):
    pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is needed for the export")
    prefix = tmp_path / "x"
    assert wbt(["model", "export", str(model_path), "--out", str(prefix)]) == 0
    target = tmp_path / "x.r_dbn.bif"
    target.write_text("keep me")
    assert wbt(["model", "export", str(model_path), "--out", str(prefix)]) == 2
    assert "exists" in capsys.readouterr().err
    assert target.read_text() == "keep me"
    assert wbt(["model", "export", str(model_path), "--out", str(prefix), "--force"]) == 0
    assert target.read_text().startswith("network")


def test_unrolled_network_names_slices_by_event(model):
    pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is needed for the export")
    from wbt_ros.model.pgmpy_export import unrolled_network

    net = unrolled_network(model, ["robot", "scooter", "scooter"])
    nodes = set(net.nodes())
    assert {"w_0", "t_0", "wO_0", "aO_1", "w_1", "i_2", "aR_2", "al_2", "t_3", "al_3"} <= nodes
    assert "aR_1" not in nodes and "aO_2" not in nodes and "i_1" not in nodes
    assert net.get_cpds("w_2").variables == ["w_2", "w_1", "al_2", "t_2"]
    assert net.get_cpds("i_2").variables == ["i_2", "w_1"]


# --- wbt policy --------------------------------------------------------------------------


def test_policy_json_matches_the_engine_and_refuses_overwrite(model, model_path, tmp_path, capsys):
    from wbt_ros.engine import CompiledModel, prior
    from wbt_ros.engine import decision as D

    out = tmp_path / "policy.json"
    assert (
        wbt(
            ["policy", "--model", str(model_path), "--objective", "tradeoff", "--yield-cost", "0.1", "--json", str(out)]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "value of information" in printed and "w[k-1]" in printed
    rep = json.loads(out.read_text())
    cm = CompiledModel.from_model(model)
    eu = D.expected_utilities(cm, prior(cm), "tradeoff", 0.1)
    assert rep["no_evidence"]["expected_utility"]["yield"] == pytest.approx(eu[1], abs=1e-12)
    assert [row["yield_cost"] for row in rep["tradeoff_cost_sweep"]] == pytest.approx(np.arange(0, 1.0001, 0.05))
    assert set(rep["value_of_information"]) == {"w[k-1]", "t[k-1]", "i[k]"}
    assert len(rep["policy_by_w_bin"]) == 6 and set(rep["policy_by_intention"]) == {"unyield", "yield"}
    # The sweep is the cost-free EU gap against each C: yield while C <= EU(yield) - EU(unyield) at C = 0.
    eu0 = D.expected_utilities(cm, prior(cm), "tradeoff", 0.0)
    for row in rep["tradeoff_cost_sweep"]:
        assert row["no_evidence"] == ("yield" if eu0[1] - row["yield_cost"] >= eu0[0] else "unyield")
    before = out.read_text()
    assert wbt(["policy", "--model", str(model_path), "--json", str(out)]) == 2
    assert out.read_text() == before


def test_policy_with_a_missing_model_is_one_line(tmp_path, capsys):
    assert wbt(["policy", "--model", str(tmp_path / "none.yaml")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "none.yaml" in err

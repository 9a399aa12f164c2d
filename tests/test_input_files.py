"""Input files that cannot hang or exhaust the process (issue 17, item 4): regular files only,
size caps, plain YAML with bounded depth and alias expansion, CPD shapes checked before arrays
are built; and output files created with the umask's mode (issue 19)."""

from __future__ import annotations

import os
import stat

import numpy as np
import pytest
import yaml

from wbt_ros.cli import main as wbt
from wbt_ros.files import FileRefused, atomic_path, read_regular_file, write_atomic
from wbt_ros.model import ModelFileError, load_model, random_model, save_model
from wbt_ros.model.model_file import MAX_MODEL_FILE_BYTES
from wbt_ros.node import check_params_file
from wbt_ros.plain_yaml import MAX_DEPTH, MAX_EXPANDED_NODES, PlainYAMLError, load_plain_yaml


def alias_bomb() -> str:
    """The 'billion laughs': nine levels of nine aliases, 9**9 strings from a few hundred bytes."""
    text, names = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n', "abcdefghi"
    for i in range(1, 9):
        text += f"{names[i]}: &{names[i]} [" + ",".join(["*" + names[i - 1]] * 9) + "]\n"
    return text


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.yaml"
    os.mkfifo(path)
    return path


@pytest.fixture
def model_path(tmp_path):
    return save_model(random_model(np.random.default_rng(5)), tmp_path / "model.yaml")


# --- reading: regular files only, never blocking, bounded ----------------------------------------


def test_a_fifo_device_or_directory_is_refused_without_being_read(fifo, tmp_path):
    # No writer ever opens the FIFO: a blocking open or read would hang this test for good.
    for path, words in ((fifo, "FIFO"), ("/dev/zero", "character device"), (tmp_path, "directory")):
        with pytest.raises(FileRefused) as info:
            read_regular_file(path, 1 << 20)
        assert words in str(info.value) and "not a regular file" in str(info.value)


def test_a_file_beyond_its_size_bound_is_refused(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_bytes(b"x" * 1001)
    with pytest.raises(FileRefused, match="1001 bytes, more than the 1000 allowed"):
        read_regular_file(big, 1000)
    assert read_regular_file(big, 1001) == b"x" * 1001
    with pytest.raises(FileNotFoundError):
        read_regular_file(tmp_path / "missing", 10)


@pytest.mark.parametrize("case", ["fifo", "/dev/zero", "directory", "too large"])
def test_model_file_that_is_not_a_bounded_regular_file_is_one_line(case, fifo, tmp_path):
    path = {"fifo": fifo, "/dev/zero": "/dev/zero", "directory": tmp_path}.get(case)
    if case == "too large":
        path = tmp_path / "huge.yaml"
        with open(path, "wb") as fh:
            fh.truncate(MAX_MODEL_FILE_BYTES + 1)  # sparse: no disk used
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg and ("not a regular file" in msg or "allowed" in msg)


# --- plain YAML ----------------------------------------------------------------------------------


def test_an_alias_bomb_is_refused_before_it_is_expanded():
    bomb = alias_bomb()
    assert len(bomb) < 600
    with pytest.raises(PlainYAMLError, match=f"more than {MAX_EXPANDED_NODES} values"):
        load_plain_yaml(bomb)


def test_recursive_aliases_and_deep_nesting_are_refused_with_their_position():
    with pytest.raises(PlainYAMLError, match="recursive"):
        load_plain_yaml("a: &a [1, *a]\n")
    # 100,000 nested '[' crash libyaml's C composer (SIGSEGV) and take minutes in its parser.
    for text in ("[" * 100_000 + "]" * 100_000, "- " * 100_000 + "x", "{a: " * 100_000 + "}" * 100_000):
        with pytest.raises(PlainYAMLError) as info:
            load_plain_yaml(text)
        assert "line 1" in str(info.value)
    assert load_plain_yaml("[" * MAX_DEPTH + "]" * MAX_DEPTH) is not None


def test_a_few_aliases_within_the_bound_still_load():
    assert load_plain_yaml("a: &x [1, 2]\nb: *x\n") == {"a": [1, 2], "b": [1, 2]}


def test_an_integer_too_long_for_python_is_a_yaml_error_not_a_crash():
    with pytest.raises(PlainYAMLError, match="ValueError"):
        load_plain_yaml("a: " + "1" * 5000)


def test_model_file_with_an_alias_bomb_is_one_line(tmp_path):
    bomb = tmp_path / "bomb.yaml"
    bomb.write_text("kind: wbt_ros/model\nschema_version: 1\n" + alias_bomb())
    with pytest.raises(ModelFileError) as info:
        load_model(bomb)
    assert "\n" not in str(info.value) and str(bomb) in str(info.value) and "alias" in str(info.value)


def test_a_table_too_large_for_its_cpd_is_refused_before_it_is_built(model_path):
    doc = yaml.safe_load(model_path.read_text())
    doc["cpds"]["initial"]["w[k-1]"]["values"] = [[0.5] * 30_000] * 6  # one shared row, 180,000 values
    bad = model_path.with_name("wide.yaml")
    bad.write_text(yaml.safe_dump(doc))
    with pytest.raises(ModelFileError, match=r"CPD w\[k-1\]: shape \(6, 30000\), expected"):
        load_model(bad)


def test_save_model_writes_no_aliases_even_for_shared_metadata(tmp_path):
    model = random_model(np.random.default_rng(1))
    shared = {"prior": [1.0, 1.0]}
    model.metadata.update(first=shared, second=shared)
    path = save_model(model, tmp_path / "shared.yaml")
    assert "&id" not in path.read_text() and "*id" not in path.read_text()
    assert load_model(path).metadata["second"] == shared


@pytest.mark.parametrize("case", ["alias bomb", "fifo"])
def test_wbt_model_check_refuses_an_alias_bomb_and_a_fifo_in_one_line(case, fifo, tmp_path, capsys):
    path = fifo
    if case == "alias bomb":
        path = tmp_path / "bomb.yaml"
        path.write_text(alias_bomb())
    assert wbt(["model", "check", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "Traceback" not in err


@pytest.mark.parametrize("case", ["fifo", "alias bomb", "too deep"])
def test_a_parameter_file_that_could_hang_or_explode_is_one_line(case, fifo, tmp_path):
    path = fifo
    if case != "fifo":
        path = tmp_path / "params.yaml"
        text = alias_bomb() if case == "alias bomb" else "/**:\n  ros__parameters:\n    x: " + "[" * 50 + "]" * 50
        path.write_text(text)
    problem = check_params_file(str(path))
    assert problem and "\n" not in problem and str(path) in problem


# --- writing: the umask decides the mode ---------------------------------------------------------


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_output_files_get_the_mode_the_umask_allows(umask, mode, tmp_path):
    old = os.umask(umask)
    try:
        write_atomic(tmp_path / "out.json", "{}")
        with atomic_path(tmp_path / "figure.png") as tmp:
            tmp.write_bytes(b"png")
        model = save_model(random_model(np.random.default_rng(2)), tmp_path / "model.yaml")
    finally:
        os.umask(old)
    for path in (tmp_path / "out.json", tmp_path / "figure.png", model):
        assert stat.S_IMODE(path.stat().st_mode) == mode, path
    assert sorted(p.name for p in tmp_path.iterdir()) == ["figure.png", "model.yaml", "out.json"]


def test_wbt_policy_json_respects_the_umask(model_path, tmp_path, capsys):
    out = tmp_path / "policy.json"
    old = os.umask(0o022)
    try:
        assert wbt(["policy", "--model", str(model_path), "--json", str(out)]) == 0
    finally:
        os.umask(old)
    assert stat.S_IMODE(out.stat().st_mode) == 0o644

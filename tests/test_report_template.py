"""The report template and its renderer (wbt_ros/fitting/report/markdown_template.py, report/templates/).

The report's text itself is pinned by regenerating docs/REPRODUCTION.md byte for byte
(`wbt report --force`), and its data-dependence by tests/test_evaluate.py (another data set,
other counts); here: the renderer's rules, and that the template writes no result by hand.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from wbt_ros.fitting.paper import reported
from wbt_ros.fitting.report.markdown_template import Blocks, TemplateError

REPO = Path(__file__).resolve().parents[1]
TEMPLATES = REPO / "wbt_ros" / "fitting" / "report" / "templates"

SOURCE = """::: # a comment, dropped
::: head
# Title $name

$rows
tail $$5
::: inline
, as $who says
::: tailing_blank
a

"""


def test_blocks_keep_their_text_exactly_and_substitute_values():
    b = Blocks(SOURCE)
    assert b.names() == ("head", "inline", "tailing_blank")
    assert b.text("head", name="x", rows=["| 1 |", "| 2 |"]) == "# Title x\n\n| 1 |\n| 2 |\ntail $5"
    assert b.text("inline", who="the paper") == ", as the paper says"
    assert b.lines("tailing_blank") == ["a", ""]  # the blank line kept, the file's final newline not


def test_a_line_holding_only_an_empty_list_vanishes_without_a_blank_line():
    assert Blocks(SOURCE).lines("head", name="x", rows=[]) == ["# Title x", "", "tail $5"]


@pytest.mark.parametrize(
    "block, values, message",
    [
        ("head", {"rows": []}, r"block 'head': no value for \$name"),
        ("head", {"name": ["a"], "rows": []}, r"\$name is a list of lines"),
        ("nowhere", {}, "no block 'nowhere'"),
    ],
)
def test_a_missing_value_a_misplaced_list_or_an_unknown_block_is_an_error(block, values, message):
    with pytest.raises(TemplateError, match=message):
        Blocks(SOURCE, "t.md").text(block, **values)


def test_text_before_the_first_block_and_repeated_blocks_are_refused():
    with pytest.raises(TemplateError, match="t.md:1: text before"):
        Blocks("stray\n::: a\n", "t.md")
    with pytest.raises(TemplateError, match="t.md:3: empty or repeated block name 'a'"):
        Blocks("::: a\nx\n::: a\n", "t.md")


def test_the_packaged_template_loads_and_uses_only_valid_placeholders():
    blocks = Blocks.packaged("reproduction.md")
    assert {"report", "selected", "policy_rows", "intention"} <= set(blocks.names())
    text = (TEMPLATES / "reproduction.md").read_text(encoding="utf-8")
    # a "$" is a placeholder or an escaped dollar, never a stray character
    assert not re.search(r"\$(?![\w{$])", text.replace("$$", "")), "stray $ in the template"


def _committed_counts() -> set[str]:
    """The study's counts as the committed evaluation recorded them (what a literal would copy)."""
    doc = json.loads((REPO / "docs" / "figures" / "evaluation.json").read_text())
    meta = doc["meta"]
    numbers = {meta["participants"], meta["events"], *meta["scored_events"].values()}
    numbers |= {doc["loglik"][n]["transitions"] for n in ("r_dbn", "o_dbn")}
    return {str(n) for n in numbers if n > 50}  # large enough not to be a section number or a year


def test_the_template_and_its_filler_write_no_count_or_paper_figure_by_hand():
    sources = {p: p.read_text(encoding="utf-8") for p in sorted(TEMPLATES.glob("*.md"))}
    for path in sorted((REPO / "wbt_ros" / "fitting").glob("*report*.py")):
        sources[path] = path.read_text(encoding="utf-8")
    paper = [f"{v:.2f}" for v in reported.PAPER_LOGLIK.values()]
    paper += [f"{100 * v:.0f} %" for v in reported.PAPER_ACCURACY.values()]
    paper += [f"{reported.PAPER_LOW_WELLBEING_UNYIELD:g}"]
    counts = _committed_counts()
    assert counts, "no counts read"
    offenders = []
    for path, text in sources.items():
        for n, line in enumerate(text.splitlines(), 1):
            tokens = set(re.findall(r"(?<![\w.])\d+(?![\w.])", line))
            found = sorted(tokens & counts) + [p for p in paper if p in line]
            if found:
                offenders.append(f"{path.relative_to(REPO)}:{n}: {found}")
    assert not offenders, "counts or paper figures written by hand:\n" + "\n".join(offenders)


def test_a_report_without_the_selected_model_leaves_no_trace_of_its_sections(tmp_path):
    """Also where the off-policy section (8) is checked to be appended: one ``wbt report`` run
    serves both (a report takes tens of seconds; the section does not depend on section 7)."""
    pytest.importorskip("pgmpy", reason="pgmpy (optional group 'fit') is not installed")
    pytest.importorskip("matplotlib", reason="matplotlib (optional group 'fit') is not installed")
    import numpy as np

    from wbt_ros.cli import main
    from wbt_ros.fitting.data.event_log import write_event_log
    from wbt_ros.fitting.data.synthetic import sample_event_log
    from wbt_ros.model import random_model, save_model

    rng = np.random.default_rng(12)
    model = random_model(rng)
    model_path = save_model(model, tmp_path / "model.yaml")
    log = tmp_path / "events.csv"
    write_event_log(sample_event_log(model, 40, rng), log)
    out = tmp_path / "REPRODUCTION.md"
    argv = ["report", "--data", str(log), "--model", str(model_path), "--out", str(out), "--repeats", "2"]
    assert main(argv + ["--selected", "none", "--quiet"]) == 0
    text = out.read_text()
    assert "## 7." not in text and "authors' utility node" not in text
    assert "the paper's r(597) implies 599" in text and "40 riders" in text and "80 rides" in text
    assert "(section 5).\n\n## JSON keys" in text  # the absent section 7 leaves no blank lines behind
    assert "$" not in text.replace("$WBT_STUDY_DATA", "")  # no placeholder left unfilled
    # the off-policy section, appended from figures/off_policy.json
    assert "## 8. Off-policy evaluation" in text and "figures/off_policy.json" in text
    doc = json.loads((out.parent / "figures" / "off_policy.json").read_text())
    assert set(doc["policies"]) >= {"cim-wellbeing", "follow-intention", "always-yield", "study-random"}
    for row in doc["policies"]:
        assert f"| {row}:" in text

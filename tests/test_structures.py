"""The scored structures of the evaluation are the model definition's, i.e. the paper's.

``wbt_ros/fitting/estimators/structures.py`` derives them from ``wbt_ros/model/definition.py``; this test
states the paper's final structures once more (IJCAI-25, the two 2-slice DBNs) so that a change
of the definition cannot pass unnoticed.
"""

from __future__ import annotations

import pytest

pytest.importorskip("scipy", reason="scipy (optional group 'fit') is not installed")
pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")

from wbt_ros.fitting.estimators.structures import ALTERNATIVES, O_DBN, R_DBN, ROOTS, edit_edges  # noqa: E402 -- after the importorskips
from wbt_ros.model.definition import CPDSpec  # noqa: E402

PAPER_ROOTS = (CPDSpec("t[k-1]", ()), CPDSpec("w[k-1]", ("t[k-1]",)))
PAPER_R_DBN = PAPER_ROOTS + (
    CPDSpec("i[k]", ("w[k-1]",)),
    CPDSpec("t[k]", ("t[k-1]", "aR[k]", "al[k]")),
    CPDSpec("w[k]", ("w[k-1]", "al[k]", "t[k]")),
)
PAPER_O_DBN = PAPER_ROOTS + (
    CPDSpec("t[k]", ("t[k-1]",)),
    CPDSpec("w[k]", ("w[k-1]", "aO[k]", "t[k]")),
)


def test_the_scored_structures_derived_from_the_definition_are_the_papers():
    assert ROOTS == PAPER_ROOTS
    assert R_DBN.cpds == PAPER_R_DBN
    assert O_DBN.cpds == PAPER_O_DBN


def _edges(cpds):
    return {(p, s.variable) for s in cpds for p in s.parents}


@pytest.mark.parametrize(
    "name, removed, added",
    [
        ("r_no_t_to_w", {("t[k]", "w[k]")}, set()),
        ("r_no_al", {("al[k]", "w[k]"), ("al[k]", "t[k]")}, set()),
        ("r_no_al_to_w", {("al[k]", "w[k]")}, set()),
        ("r_no_al_to_t", {("al[k]", "t[k]")}, set()),
        ("r_no_aR_to_t", {("aR[k]", "t[k]")}, set()),
        ("r_aR_to_w", set(), {("aR[k]", "w[k]")}),
        ("r_intention_root", {("w[k-1]", "i[k]")}, set()),
        ("o_no_t_to_w", {("t[k]", "w[k]")}, set()),
        ("o_aO_to_t", set(), {("aO[k]", "t[k]")}),
        ("o_no_aO", {("aO[k]", "w[k]")}, set()),
    ],
)
def test_each_alternative_changes_exactly_the_named_edges_of_its_papers_structure(name, removed, added):
    [alt] = [s for s in ALTERNATIVES if s.name == name]
    base = R_DBN if alt.network == "r_dbn" else O_DBN
    assert _edges(base.cpds) - _edges(alt.cpds) == removed
    assert _edges(alt.cpds) - _edges(base.cpds) == added
    assert [s.variable for s in alt.cpds] == [s.variable for s in base.cpds]


def test_edge_edits_keep_the_remaining_parents_in_order_and_refuse_an_unknown_edge():
    # parent order fixes the count layout: removing al[k] leaves (w[k-1], t[k]), an added parent goes last
    [w] = [s for s in edit_edges(R_DBN.cpds, remove=(("al[k]", "w[k]"),)) if s.variable == "w[k]"]
    assert w.parents == ("w[k-1]", "t[k]")
    [w] = [s for s in edit_edges(R_DBN.cpds, add=(("aR[k]", "w[k]"),)) if s.variable == "w[k]"]
    assert w.parents == ("w[k-1]", "al[k]", "t[k]", "aR[k]")
    with pytest.raises(ValueError, match="aO\\[k\\] -> t\\[k\\]"):
        edit_edges(R_DBN.cpds, remove=(("aO[k]", "t[k]"),))

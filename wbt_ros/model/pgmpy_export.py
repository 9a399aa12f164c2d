"""pgmpy views of a :class:`WBTModel`: both two-slice networks, the unrolled network, BIF/XMLBIF.

Why this exists: pgmpy is the reference the engine is checked against (tests build the
unrolled network here and compare VariableElimination with the engine event by event), and
BIF/XMLBIF files let other tools (pgmpy, GeNIe, SamIam, bnlearn, ...) open the fitted model.

Everything is built from the CPD specs in :mod:`wbt_ros.model.definition` (explicit parent
order) and the tables of the model file -- never from the engine's compiled matrices -- so
a mistake on either side shows up as a disagreement.  pgmpy is imported inside the functions;
the engine never imports this module.

Node names:

* two-slice networks: ``w[k-1] -> "w_k_minus_1"``, ``w[k] -> "w_k"`` (BIF identifiers
  cannot contain brackets);
* unrolled network: ``"<variable>_<slice>"``, e.g. ``"w_0"``, ``"t_3"``, ``"i_2"``,
  ``"aR_2"``, ``"al_2"``, ``"aO_1"``.  Slice 0 is the initial state; slice ``k`` is the state
  after event ``k`` together with that event's action (and, for a scooter event, its
  intention and alignment).

State names are the model's: bins ``"0.0", "0.2", ..., "1.0"``; actions and intentions
``"unyield", "yield"``; alignment ``"not_aligned", "aligned"``.  A state's index in pgmpy is
the same index the engine uses.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable
from pathlib import Path

from pgmpy.factors.discrete import TabularCPD
from pgmpy.models import DiscreteBayesianNetwork
from pgmpy.readwrite import BIFWriter, XMLBIFWriter

from .definition import VARIABLES, CPDSpec, base_name
from .model_file import WBTModel, write_atomic

#: Network section per contributor of an event.
SECTION_OF_CONTRIBUTOR = {"scooter": "r_dbn", "robot": "o_dbn"}
TWO_SLICE_SECTIONS = ("r_dbn", "o_dbn")
FORMATS = {"bif": ".bif", "xmlbif": ".xml"}


def state_names(node: str) -> list[str]:
    """State names of a node in slice notation (or of a bare variable name)."""
    return list(VARIABLES[base_name(node)][1])


def two_slice_name(node: str) -> str:
    """``'w[k-1]' -> 'w_k_minus_1'``, ``'aR[k]' -> 'aR_k'``."""
    var, _, rest = node.partition("[")
    return f"{var}_{'k_minus_1' if rest == 'k-1]' else 'k'}"


def slice_namer(prev: str | int, new: str | int) -> Callable[[str], str]:
    """Map slice notation to unrolled names: ``x[k-1] -> f'{x}_{prev}'``, ``x[k] -> f'{x}_{new}'``."""

    def name(node: str) -> str:
        var, _, rest = node.partition("[")
        return f"{var}_{prev if rest == 'k-1]' else new}"

    return name


def tabular_cpd(model: WBTModel, section: str, spec: CPDSpec, name: Callable[[str], str]):
    """One pgmpy ``TabularCPD`` of ``spec`` with its parents in the spec's order."""
    variable = name(spec.variable)
    evidence = [name(p) for p in spec.parents]
    names = {variable: state_names(spec.variable)}
    names.update({name(p): state_names(p) for p in spec.parents})
    return TabularCPD(
        variable,
        spec.card,
        model.table(section, spec.variable),
        evidence=evidence or None,
        evidence_card=list(spec.parent_cards) or None,
        state_names=names,
    )


def section_cpds(model: WBTModel, section: str, name: Callable[[str], str]) -> list:
    """All CPDs of one section (fitted and fixed), renamed with ``name``.

    A CPD with the history parent ``ip[k]`` (the rider's previous stated intention) gets it as
    a uniform root of the slice: ``ip`` is always observed, so its prior never matters; set it
    as evidence (state names ``none``, ``unyield``, ``yield``).
    """
    specs = model.specs(section)
    cpds = [tabular_cpd(model, section, spec, name) for spec in specs]
    if any("ip[k]" in spec.parents for spec in specs):
        n = len(state_names("ip[k]"))
        cpds.append(TabularCPD(name("ip[k]"), n, [[1.0 / n]] * n, state_names={name("ip[k]"): state_names("ip[k]")}))
    return cpds


def _add_cpds(network, cpds: Iterable) -> None:
    for cpd in cpds:
        network.add_node(cpd.variable)
        for parent in cpd.variables[1:]:
            network.add_edge(parent, cpd.variable)
    network.add_cpds(*cpds)


def two_slice_network(model: WBTModel, section: str):
    """The R-DBN (``section='r_dbn'``) or O-DBN (``'o_dbn'``) as one pgmpy network.

    Slice k-1 carries the initial CPDs (so the network is a complete Bayesian network that
    any BN tool can open); slice k carries the section's transition CPDs.
    """
    if section not in TWO_SLICE_SECTIONS:
        raise ValueError(f"section must be one of {TWO_SLICE_SECTIONS}, got {section!r}")
    network = DiscreteBayesianNetwork()
    network.name = f"wbt_{section}"
    _add_cpds(network, section_cpds(model, "initial", two_slice_name) + section_cpds(model, section, two_slice_name))
    network.check_model()
    return network


def add_event_slice(network, model: WBTModel, contributor: str, prev: str | int, new: str | int) -> None:
    """Append one event's slice ``new`` after slice ``prev`` (nodes ``f'{x}_{new}'``).

    ``contributor`` is ``'scooter'`` (R-DBN CPDs) or ``'robot'`` (O-DBN CPDs).  Used by
    :func:`unrolled_network`; tests also hang "probe" slices off a slice this way.
    """
    try:
        section = SECTION_OF_CONTRIBUTOR[contributor]
    except KeyError:
        raise ValueError(f"contributor must be 'scooter' or 'robot', got {contributor!r}") from None
    _add_cpds(network, section_cpds(model, section, slice_namer(prev, new)))


def unrolled_network(model: WBTModel, contributors: list[str]):
    """The network unrolled over a sequence of events.

    Slice 0 holds the initial CPDs (``t_0``, ``w_0 | t_0``, ``wO_0``); event ``k`` (1-based)
    adds slice ``k`` from the R-DBN if ``contributors[k-1] == 'scooter'`` or the O-DBN if it
    is ``'robot'``.  Returns a checked ``DiscreteBayesianNetwork``.
    """
    network = DiscreteBayesianNetwork()
    network.name = "wbt_unrolled"
    _add_cpds(network, section_cpds(model, "initial", slice_namer(0, 0)))
    for k, who in enumerate(contributors, start=1):
        add_event_slice(network, model, who, k - 1, k)
    network.check_model()
    return network


def export_paths(prefix: str | os.PathLike, fmt: str) -> dict[str, Path]:
    """``PREFIX.r_dbn.bif`` and ``PREFIX.o_dbn.bif`` (``.xml`` for XMLBIF)."""
    if fmt not in FORMATS:
        raise ValueError(f"format must be one of {sorted(FORMATS)}, got {fmt!r}")
    prefix = Path(prefix)
    return {s: prefix.with_name(f"{prefix.name}.{s}{FORMATS[fmt]}") for s in TWO_SLICE_SECTIONS}


def _write(model: WBTModel, prefix, fmt: str, overwrite: bool) -> dict[str, Path]:
    paths = export_paths(prefix, fmt)
    existing = [str(p) for p in paths.values() if p.exists()]
    if existing and not overwrite:
        raise FileExistsError(f"{existing[0]}: exists; pass overwrite=True (CLI: --force) to replace it")
    texts = {}
    for section in paths:
        network = two_slice_network(model, section)
        if fmt == "bif":
            texts[section] = str(BIFWriter(network))
        else:
            texts[section] = str(XMLBIFWriter(network))
    for section, path in paths.items():  # written only once both texts exist
        write_atomic(path, texts[section])
    return paths


def write_bif(model: WBTModel, prefix: str | os.PathLike, overwrite: bool = False) -> dict[str, Path]:
    """Write ``PREFIX.r_dbn.bif`` and ``PREFIX.o_dbn.bif`` (atomic; refuses existing files)."""
    return _write(model, prefix, "bif", overwrite)


def write_xmlbif(model: WBTModel, prefix: str | os.PathLike, overwrite: bool = False) -> dict[str, Path]:
    """Write ``PREFIX.r_dbn.xml`` and ``PREFIX.o_dbn.xml`` (atomic; refuses existing files)."""
    return _write(model, prefix, "xmlbif", overwrite)

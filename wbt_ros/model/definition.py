"""The model definition shared by the engine, the fitting code, the exporters and the node.

Everything that fixes *what a number means* lives here: variable names, their states, the
6-bin discretisation of well-being/trust and both two-slice structures with an explicit
parent order for every CPD.  A CPD's table is always read against its ``CPDSpec``: values
have shape ``(card, prod(parent_cards))`` exactly as pgmpy's ``TabularCPD`` (the last parent
varies fastest), and the engine views the same numbers as a tensor
``(card, *parent_cards)``.

Slice notation: ``x[k-1]`` is the state before the event, ``x[k]`` after it.  Event ``k`` is
either a scooter (R-DBN) or a robot (O-DBN) event.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Number of bins of the continuous [0, 1] variables (w, t, wO).
N_BINS = 6
#: Value of each bin on [0, 1]: 0, 0.2, ..., 1.0 (the paper's discretisation).
BIN_VALUES = np.linspace(0.0, 1.0, N_BINS)
#: Likert 1..7 to bin edges used by the paper's authors: 0.999 + i * 7.001 / 6, i = 0..6,
#: so that 7 falls in the top bin and 1 in the bottom one.
LIKERT_EDGES = 0.999 + np.arange(N_BINS + 1) * 7.001 / N_BINS
LIKERT_MIN, LIKERT_MAX = 1.0, 7.0

#: Binary states.  Index 1 is always the "positive" state, matching the study's coding
#: (1 = yield, 1 = aligned).
ACTION_STATES = ("unyield", "yield")
ALIGNMENT_STATES = ("not_aligned", "aligned")
#: States of ``ip``, the rider's previous stated intention: index 1 + intention, 0 = none yet.
PREVIOUS_INTENTION_STATES = ("none", "unyield", "yield")
NO_PREVIOUS_INTENTION = 0
UNYIELD, YIELD = 0, 1
NOT_ALIGNED, ALIGNED = 0, 1

#: Per-slice variables: name -> (cardinality, state names, meaning).
VARIABLES: dict[str, tuple[int, tuple[str, ...], str]] = {
    "w": (N_BINS, tuple(f"{v:.1f}" for v in BIN_VALUES), "rider well-being, 6 bins on [0, 1]"),
    "t": (N_BINS, tuple(f"{v:.1f}" for v in BIN_VALUES), "rider trust in the scooter, 6 bins on [0, 1]"),
    "wO": (N_BINS, tuple(f"{v:.1f}" for v in BIN_VALUES), "other road user's (robot's) well-being, 6 bins"),
    "i": (2, ACTION_STATES, "rider intention: the scooter action the rider prefers"),
    "aR": (2, ACTION_STATES, "scooter (AV) action"),
    "aO": (2, ACTION_STATES, "other road user's (robot's) action"),
    "al": (2, ALIGNMENT_STATES, "alignment: 1 exactly when aR == i (deterministic)"),
    "ip": (
        3,
        PREVIOUS_INTENTION_STATES,
        "the rider's last stated intention before this scooter event (observed by the node; 'none' before the first)",
    ),
}

#: Two-slice edge lists, exactly the paper's final structures.
R_DBN_EDGES: tuple[tuple[str, str], ...] = (
    ("t[k-1]", "t[k]"),
    ("w[k-1]", "w[k]"),
    ("wO[k-1]", "wO[k]"),
    ("w[k-1]", "i[k]"),
    ("aR[k]", "wO[k]"),
    ("aR[k]", "t[k]"),
    ("i[k]", "al[k]"),
    ("aR[k]", "al[k]"),
    ("al[k]", "w[k]"),
    ("al[k]", "t[k]"),
    ("t[k-1]", "w[k-1]"),
    ("t[k]", "w[k]"),
)
O_DBN_EDGES: tuple[tuple[str, str], ...] = (
    ("t[k-1]", "t[k]"),
    ("w[k-1]", "w[k]"),
    ("wO[k-1]", "wO[k]"),
    ("aO[k]", "w[k]"),
    ("t[k-1]", "w[k-1]"),
    ("t[k]", "w[k]"),
)


def base_name(node: str) -> str:
    """``'w[k-1]' -> 'w'``."""
    return node.split("[", 1)[0]


def card(node: str) -> int:
    return VARIABLES[base_name(node)][0]


@dataclass(frozen=True)
class CPDSpec:
    """One conditional table: ``P(variable | parents)`` with parents in this exact order."""

    variable: str
    parents: tuple[str, ...]
    fitted: bool = True  # False: fixed by definition (deterministic alignment, action roots)

    @property
    def card(self) -> int:
        return card(self.variable)

    @property
    def parent_cards(self) -> tuple[int, ...]:
        return tuple(card(p) for p in self.parents)

    @property
    def table_shape(self) -> tuple[int, int]:
        """pgmpy layout: (card, product of parent cards)."""
        return (self.card, int(np.prod(self.parent_cards, dtype=int)))

    @property
    def tensor_shape(self) -> tuple[int, ...]:
        return (self.card, *self.parent_cards)


#: The initial slice (state before the first event): P(t[k-1]) P(w[k-1] | t[k-1]) P(wO[k-1]).
INITIAL_CPDS: tuple[CPDSpec, ...] = (
    CPDSpec("t[k-1]", ()),
    CPDSpec("w[k-1]", ("t[k-1]",)),
    CPDSpec("wO[k-1]", ()),
)
#: Scooter-contributor transition CPDs.
R_DBN_CPDS: tuple[CPDSpec, ...] = (
    CPDSpec("i[k]", ("w[k-1]",)),
    CPDSpec("t[k]", ("t[k-1]", "aR[k]", "al[k]")),
    CPDSpec("w[k]", ("w[k-1]", "al[k]", "t[k]")),
    CPDSpec("wO[k]", ("wO[k-1]", "aR[k]")),
    CPDSpec("aR[k]", (), fitted=False),
    CPDSpec("al[k]", ("i[k]", "aR[k]"), fitted=False),
)
#: Robot-contributor transition CPDs.
O_DBN_CPDS: tuple[CPDSpec, ...] = (
    CPDSpec("t[k]", ("t[k-1]",)),
    CPDSpec("w[k]", ("w[k-1]", "aO[k]", "t[k]")),
    CPDSpec("wO[k]", ("wO[k-1]",)),
    CPDSpec("aO[k]", (), fitted=False),
)

#: CPDs a model file may give with other parents than the paper's: the intention may also
#: depend on the rider's previous stated intention ``ip[k]`` (a history variable the node
#: observes: it is never part of the belief, so the engine only selects the column).
INTENTION_WITH_PREVIOUS = CPDSpec("i[k]", ("w[k-1]", "ip[k]"))
#: The widest parents the filter can carry for the rider's transition CPDs: the paper's parents
#: then, appended, every other variable the filter already knows at that step -- the previous
#: joint state ``(w[k-1], t[k-1])`` (the belief's 36 states) and the event's action (and
#: alignment).  Any such table is exact in the filter: one event stays one 36 x 36 kernel
#: ``P(t' | w, t, .) P(w' | w, t, t', .)`` (``engine/kernels.py``).  What the logistic baseline
#: conditions on (``w[k-1]``, ``t[k-1]``, the condition) is a subset of each.
WIDE_SPECS: dict[tuple[str, str], CPDSpec] = {
    ("r_dbn", "t[k]"): CPDSpec("t[k]", ("t[k-1]", "aR[k]", "al[k]", "w[k-1]")),
    ("r_dbn", "w[k]"): CPDSpec("w[k]", ("w[k-1]", "al[k]", "t[k]", "t[k-1]", "aR[k]")),
    ("o_dbn", "t[k]"): CPDSpec("t[k]", ("t[k-1]", "w[k-1]", "aO[k]")),
    ("o_dbn", "w[k]"): CPDSpec("w[k]", ("w[k-1]", "aO[k]", "t[k]", "t[k-1]")),
}
ALTERNATIVE_SPECS: dict[tuple[str, str], tuple[CPDSpec, ...]] = {
    ("r_dbn", "i[k]"): (INTENTION_WITH_PREVIOUS,),
    **{key: (spec,) for key, spec in WIDE_SPECS.items()},
}


def widen_for(section: str, table: np.ndarray, spec: CPDSpec, lead: int = 0) -> np.ndarray:
    """A table of ``spec`` (its parents a prefix of the section's wide spec) in the layout of
    :data:`WIDE_SPECS`, constant along the added parents (a view; ``lead`` leading axes kept).

    The values are the same numbers, so a kernel built from the widened table is the paper's
    kernel bit for bit."""
    return _widen(table, spec, WIDE_SPECS[(section, spec.variable)], lead)


def _widen(table: np.ndarray, spec: CPDSpec, wide: CPDSpec, lead: int) -> np.ndarray:
    if spec.parents == wide.parents:
        return table
    if wide.parents[: len(spec.parents)] != spec.parents:
        raise ValueError(f"{spec.variable}: parents {spec.parents} are not a prefix of {wide.parents}")
    extra = len(wide.parents) - len(spec.parents)
    shaped = table.reshape(table.shape[: lead + 1 + len(spec.parents)] + (1,) * extra)
    return np.broadcast_to(shaped, table.shape[:lead] + wide.tensor_shape)


def previous_intention_state(intention: int | None) -> int:
    """``ip`` state index of a last stated intention (None = none stated yet)."""
    return NO_PREVIOUS_INTENTION if intention is None else 1 + int(intention)


#: Section name in the model file -> its CPD specs.
SECTIONS: dict[str, tuple[CPDSpec, ...]] = {
    "initial": INITIAL_CPDS,
    "r_dbn": R_DBN_CPDS,
    "o_dbn": O_DBN_CPDS,
}


def fixed_cpd(spec: CPDSpec) -> np.ndarray:
    """Tables fixed by definition, in tensor layout.

    Alignment is deterministic (al = 1 exactly when aR == i); action roots are uniform,
    which never matters because actions are always observed or decided.
    """
    if spec.variable == "al[k]":
        table = np.zeros((2, 2, 2))
        for i in range(2):
            for a in range(2):
                table[ALIGNED if i == a else NOT_ALIGNED, i, a] = 1.0
        return table
    if spec.parents == ():
        return np.full(spec.card, 1.0 / spec.card)
    raise KeyError(f"{spec.variable} is not a fixed CPD")


def alignment(intention: int, action: int) -> int:
    return ALIGNED if intention == action else NOT_ALIGNED


def _check_edges() -> None:
    """The CPD specs and the edge lists must describe the same graphs (import-time guard)."""
    for edges, cpds in ((R_DBN_EDGES, INITIAL_CPDS + R_DBN_CPDS), (O_DBN_EDGES, INITIAL_CPDS + O_DBN_CPDS)):
        from_specs = {(p, s.variable) for s in cpds for p in s.parents}
        mentioned = {n for e in edges for n in e}
        from_specs = {e for e in from_specs if e[0] in mentioned and e[1] in mentioned}
        assert from_specs == set(edges), sorted(from_specs ^ set(edges))


_check_edges()

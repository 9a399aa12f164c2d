"""The pgmpy side of the engine-equivalence tests (a test helper, not a test module).

An engine event list (the same objects the tracker consumes) is translated *independently*
of the engine into evidence on the unrolled pgmpy network built by
:mod:`wbt_ros.model.pgmpy_export` from the model's CPD tables:

* ``RobotAction(a)`` / ``ScooterAction(a)`` add slice ``k`` with ``aO_k`` / ``aR_k = a``;
* ``RiderIntention(i)`` is evidence ``i_{k+1} = i`` on the scooter slice it belongs to;
* a ``RiderReport`` adds a child node ``rw_{k}_{n}`` of ``w_k`` (``rt_{k}_{n}`` of ``t_k``)
  with CPD = the report likelihood matrix, observed at the report's bin (virtual evidence).

The next decision's expected utilities are computed on a scooter slice after the current
one: the real slice ``k+1`` when the decision is open, otherwise a "probe" slice ``p{k}``
hanging off slice ``k`` (unobserved, so it changes nothing else: pgmpy prunes barren nodes).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from wbt_ros.engine.events import Contributor, RiderIntention, RiderReport, RobotAction, ScooterAction
from wbt_ros.model.definition import ACTION_STATES, BIN_VALUES, N_BINS, VARIABLES
from wbt_ros.model.discretize import likert_to_bin
from wbt_ros.model.pgmpy_export import add_event_slice, unrolled_network

BINS = list(VARIABLES["w"][1])


@dataclass
class Checkpoint:
    """State of the evidence after one event of the list."""

    event_index: int
    slice: int
    evidence: dict
    decision_slice: str  # label of the scooter slice of the next decision
    intention: int | None  # known intention of the open decision


@dataclass
class Reference:
    model: object
    events: list
    report_matrix: np.ndarray
    checkpoints: list[Checkpoint] = field(default_factory=list)

    def __post_init__(self):
        from pgmpy.factors.discrete import TabularCPD
        from pgmpy.inference import VariableElimination

        contributors, evidence, reports, probes = [], {}, [], set()
        k, open_decision, intention = 0, False, None
        for n, ev in enumerate(self.events):
            if isinstance(ev, Contributor):
                open_decision = ev.who == "scooter"
                continue
            if isinstance(ev, RobotAction):
                contributors.append("robot")
                k += 1
                evidence[f"aO_{k}"] = ACTION_STATES[ev.action]
            elif isinstance(ev, ScooterAction):
                contributors.append("scooter")
                k += 1
                evidence[f"aR_{k}"] = ACTION_STATES[ev.action]
                open_decision, intention = False, None
            elif isinstance(ev, RiderIntention):
                evidence[f"i_{k + 1}"] = ACTION_STATES[ev.intention]
                intention = ev.intention
            elif isinstance(ev, RiderReport):
                for var, score in (("w", ev.wellbeing), ("t", ev.trust)):
                    if score is not None:
                        node = f"r{var}_{k}_{n}"
                        reports.append((node, f"{var}_{k}"))
                        evidence[node] = BINS[likert_to_bin(score)]
            else:
                raise TypeError(f"unsupported event {ev!r}")
            if open_decision:
                decision = str(k + 1)
            else:
                decision = f"p{k}"
                probes.add(k)
            self.checkpoints.append(Checkpoint(n, k, dict(evidence), decision, intention))

        net = unrolled_network(self.model, contributors)
        for k in sorted(probes):
            add_event_slice(net, self.model, "scooter", k, f"p{k}")
        for node, parent in reports:
            net.add_edge(parent, node)
            net.add_cpds(
                TabularCPD(
                    node,
                    N_BINS,
                    self.report_matrix,
                    evidence=[parent],
                    evidence_card=[N_BINS],
                    state_names={node: BINS, parent: BINS},
                )
            )
        net.check_model()
        self.network = net
        self.ve = VariableElimination(net)

    # -- queries --------------------------------------------------------------------------
    def joint(self, variables: list[str], evidence: dict) -> np.ndarray:
        """P(variables | evidence) as an array indexed in the order of ``variables``."""
        phi = self.ve.query(variables, evidence=evidence, show_progress=False)
        for v in phi.variables:  # state order must be the model's (index = engine index)
            assert list(phi.state_names[v]) == list(self.network.get_cpds(v).state_names[v])
        return np.transpose(phi.values, [phi.variables.index(v) for v in variables])

    def state(self, cp: Checkpoint) -> tuple[np.ndarray, np.ndarray]:
        """(P(w_k, t_k) as 6x6, P(wO_k)) at a checkpoint."""
        k = cp.slice
        p = self.joint([f"w_{k}", f"t_{k}", f"wO_{k}"], cp.evidence)
        return p.sum(axis=2), p.sum(axis=(0, 1))

    def p_intention_yield(self, cp: Checkpoint) -> float:
        if cp.intention is not None:
            return float(cp.intention)
        return float(self.joint([f"i_{cp.decision_slice}"], cp.evidence)[1])

    def outcome_means(self, cp: Checkpoint, extra: dict | None = None) -> np.ndarray:
        """E[w], E[t], E[wO] of the decision slice for aR = unyield, yield: shape (2, 3)."""
        s = cp.decision_slice
        out = np.empty((2, 3))
        for a in (0, 1):
            ev = {**cp.evidence, **(extra or {}), f"aR_{s}": ACTION_STATES[a]}
            p = self.joint([f"w_{s}", f"t_{s}", f"wO_{s}"], ev)
            out[a] = [p.sum(axis=(1, 2)) @ BIN_VALUES, p.sum(axis=(0, 2)) @ BIN_VALUES, p.sum(axis=(0, 1)) @ BIN_VALUES]
        return out


def utilities(means: np.ndarray, yield_cost: float) -> dict[str, np.ndarray]:
    """EU per objective from :meth:`Reference.outcome_means` (the README's definitions)."""
    return {
        "wellbeing": means[:, 0].copy(),
        "trust": means[:, 1].copy(),
        "tradeoff": means[:, 0] + means[:, 2] - np.array([0.0, yield_cost]),
    }


def best(eu: np.ndarray) -> int:
    """argmax with ties to yield (1)."""
    return 1 if eu[1] >= eu[0] else 0


def random_events(
    rng: np.random.Generator,
    n_events: int,
    p_known_intention: float = 0.5,
    p_report: float = 0.35,
    one_report_per_slice: bool = False,
) -> list:
    """A valid protocol sequence of ``n_events`` robot/scooter events with optional reports.

    ``one_report_per_slice``: for exact (sd 0) reports, two reports of the same state may
    contradict each other (probability 0, rejected by the engine), so allow only one.
    """
    reported = [False]

    def maybe_report(out):
        if one_report_per_slice and reported[0]:
            return
        if rng.random() < p_report:
            reported[0] = True
            w = float(rng.uniform(1, 7)) if rng.random() < 0.8 else None
            t = float(rng.uniform(1, 7)) if (w is None or rng.random() < 0.6) else None
            out.append(RiderReport(wellbeing=w, trust=t))

    out: list = []
    maybe_report(out)
    for _ in range(n_events):
        if rng.random() < 0.5:
            out += [Contributor("robot"), RobotAction(int(rng.integers(2)))]
            reported[0] = False
        else:
            out.append(Contributor("scooter"))
            if rng.random() < p_known_intention:
                out.append(RiderIntention(int(rng.integers(2))))
                if rng.random() < 0.15:
                    maybe_report(out)  # a report while the decision is open
            out.append(ScooterAction(int(rng.integers(2))))
            reported[0] = False
        maybe_report(out)
    return out

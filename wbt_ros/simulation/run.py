"""Policy simulation: many simulated trips per policy, on common random numbers.

Every policy meets the same riders: trip ``n`` of chunk ``c`` draws all its uniform numbers
from ``default_rng([seed, c])`` in a fixed order whatever the policy does, so the initial
states, contributors, robot actions and the uniforms behind every transition are shared and
policy differences are paired (their intervals are those of paired differences).  The
node-side belief is the batched filter (:mod:`wbt_ros.engine.batch`), i.e. what the node
would believe; the rider is the model itself (:mod:`.rider`).

What this measures and what not: the simulated rider *is* the fitted model, so the results
say what each policy does if the model is right.  Whether the model is right about riders is
what the off-policy evaluation on the study (:mod:`wbt_ros.fitting.off_policy.estimates`) asks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..engine import batch
from ..engine.kernels import CompiledModel
from ..engine.lookahead import Planning
from ..engine.report_likelihood import ReportLikelihood
from ..model.definition import BIN_VALUES, YIELD
from ..model.model_file import WBTModel
from ..progress import progress_bar as optional_bar
from .policies import DecisionContext, make_policy
from .prompting import Prompter, Prompting
from .rider import GenerativeRider, report_values

CONTRIBUTOR_MODES = ("alternating", "random", "fixed")
METRICS = ("mean_w", "mean_t", "mean_wo", "end_w", "end_t", "end_wo", "yield_rate", "utility")
#: z of a two-sided 95 % normal interval
Z95 = 1.959963984540054


@dataclass(frozen=True)
class Contributors:
    """Who acts at each event: alternating (``first`` first), random (scooter w.p. ``p_scooter``),
    or ``fixed`` sequences (``kinds`` (m, K) of ROBOT/SCOOTER/PAD and ``robot_actions`` (m, K),
    -1 = drawn; trip n uses row n % m), e.g. taken from an event log or a bag."""

    mode: str = "alternating"
    p_scooter: float = 0.5
    first: str = "robot"
    kinds: np.ndarray | None = None
    robot_actions: np.ndarray | None = None
    source: str = ""

    def __post_init__(self):
        if self.mode not in CONTRIBUTOR_MODES:
            raise ValueError(f"contributors must be one of {CONTRIBUTOR_MODES}, got {self.mode!r}")
        if not 0.0 <= self.p_scooter <= 1.0:
            raise ValueError(f"p_scooter must be in [0, 1], got {self.p_scooter!r}")
        if self.mode == "fixed" and (self.kinds is None or self.kinds.ndim != 2 or len(self.kinds) == 0):
            raise ValueError("fixed contributors need a non-empty (sequences, events) kinds array")

    def fixed_kinds(self) -> np.ndarray:
        """``kinds`` of mode ``fixed`` (``__post_init__`` has refused a fixed mode without them)."""
        if self.kinds is None:
            raise ValueError(f"contributors of mode {self.mode!r} have no fixed sequences")
        return self.kinds

    def planning(self) -> tuple[float, tuple[str, ...]]:
        """What a look-ahead planner is told about later contributors: (p_scooter, schedule)."""
        if self.mode == "alternating":
            return 0.5, ("robot", "scooter")  # after a scooter decision the robot acts, and so on
        if self.mode == "random":
            return self.p_scooter, ()
        kinds = self.fixed_kinds()
        acting = kinds[kinds != batch.PAD]
        return float(np.mean(acting == batch.SCOOTER)) if len(acting) else 0.5, ()

    def describe(self) -> str:
        if self.mode == "alternating":
            return f"alternating, {self.first} first"
        if self.mode == "random":
            return f"random, P(scooter) = {self.p_scooter:g}"
        return f"fixed sequences from {self.source or 'a log'} ({len(self.fixed_kinds())} sequence(s))"


@dataclass(frozen=True)
class SimulationConfig:
    trips: int = 10_000
    events: int = 10
    contributors: Contributors = field(default_factory=Contributors)
    p_robot_yield: float = 0.5
    intentions_stated: bool = True
    report_probability: float = 0.0
    report_sd_bins: float = 0.5
    objective: str = "wellbeing"  # the utility policies are judged by (and look-ahead / oracle use)
    yield_cost: float = 0.0
    horizon: int = 3
    seed: int = 0
    chunk: int = 8192
    progress: bool = False
    #: questions to the rider before decisions (None: none, the plain simulation; .prompting)
    prompting: Prompting | None = None

    def planning(self) -> Planning:
        p, schedule = self.contributors.planning()
        return Planning(
            max(1, self.horizon),
            p,
            self.p_robot_yield,
            schedule,
            "stated" if self.intentions_stated else "marginalised",
        )

    def n_events(self) -> int:
        return self.contributors.fixed_kinds().shape[1] if self.contributors.mode == "fixed" else self.events


def interval(x: np.ndarray) -> dict[str, float]:
    """Mean and 95 % normal interval over trips (NaN entries ignored)."""
    x = np.asarray(x, dtype=float)
    x = x[~np.isnan(x)]
    if len(x) == 0:
        return {"mean": math.nan, "ci_low": math.nan, "ci_high": math.nan, "n": 0}
    m = float(x.mean())
    half = Z95 * float(x.std(ddof=1)) / math.sqrt(len(x)) if len(x) > 1 else math.nan
    return {"mean": m, "ci_low": m - half, "ci_high": m + half, "n": int(len(x))}


def _utility(objective: str, w, t, wo, yielded, cost) -> np.ndarray:
    if objective == "wellbeing":
        return BIN_VALUES[w]
    if objective == "trust":
        return BIN_VALUES[t]
    return BIN_VALUES[w] + BIN_VALUES[wo] - cost * yielded


def _rows(mask: np.ndarray):
    """Row selector: a full slice (no copies) when every row is selected, None when none is."""
    if mask.all():
        return slice(None)
    rows = np.flatnonzero(mask)
    return rows if len(rows) else None


def _turn(cfg: SimulationConfig, k: int, u: np.ndarray, rows_fixed) -> tuple[np.ndarray, np.ndarray]:
    """Who acts at event ``k`` of each trip (batch.ROBOT, SCOOTER or PAD) and the robot's action
    (1 yield, 0 unyield) where it acts; ``u`` holds the step's uniform draws (rows 0 and 1 used)."""
    con, n = cfg.contributors, u.shape[1]
    if con.mode == "alternating":
        scooter_turn = (k % 2 == 1) == (con.first == "robot")
        kind = np.full(n, batch.SCOOTER if scooter_turn else batch.ROBOT)
    elif con.mode == "random":
        kind = np.where(u[0] < con.p_scooter, batch.SCOOTER, batch.ROBOT)
    else:
        kind = con.fixed_kinds()[rows_fixed, k]
    a_robot = (u[1] < cfg.p_robot_yield).astype(np.int64)
    if con.mode == "fixed" and con.robot_actions is not None:
        given = con.robot_actions[rows_fixed, k]
        a_robot = np.where(given >= 0, given, a_robot)
    return kind, a_robot


def _chunk(cm, rider, policy, cfg: SimulationConfig, lo: int, n: int, chunk_index: int, matrix, prompter=None) -> dict:
    rng = np.random.default_rng([cfg.seed, chunk_index])
    asking = np.random.default_rng([cfg.seed, chunk_index, 32])  # the answers' own stream
    w, t, wo = rider.initial(rng.random((3, n)))
    wt, wo_b = batch.prior(cm, n)
    k_max = cfg.n_events()
    con = cfg.contributors
    rows_fixed = (np.arange(lo, lo + n) % len(con.fixed_kinds())) if con.mode == "fixed" else None
    acc = {k: np.zeros(n) for k in ("w", "t", "wo", "u", "events", "decisions", "yields", "du", "prompts")}
    kernels = batch.scooter_kernels(cm)
    ip = np.zeros(n, dtype=np.int64)  # the rider's previous stated intention (ip state), known to the node too
    for k in range(k_max):
        u = rng.random((10, n))
        kind, a_robot = _turn(cfg, k, u, rows_fixed)
        yielded = np.zeros(n)
        rob = _rows(kind == batch.ROBOT)
        if rob is not None:
            w[rob], t[rob], wo[rob] = rider.robot(w[rob], t[rob], wo[rob], a_robot[rob], u[2:5, rob])
            wt[rob], wo_b[rob] = batch.robot_step(cm, wt[rob], wo_b[rob], a_robot[rob])
        sc = _rows(kind == batch.SCOOTER)
        if sc is not None:
            intention = rider.intention(w[sc], u[5, sc], ip[sc])
            stated = intention if cfg.intentions_stated else np.full(len(intention), -1, dtype=np.int64)
            b = batch.condition_on_intention(cm, wt[sc], stated, ip[sc])
            if prompter is not None:  # one question before the decision, maybe; the answer taken at face value
                b, stated, asked = prompter.ask(
                    b, wo_b[sc], stated, intention, w[sc], t[sc], ip[sc], asking.random((4, n))[:, sc]
                )
                acc["prompts"][sc] += asked
            ctx = DecisionContext(b, wo_b[sc], stated, w[sc], t[sc], wo[sc], intention, u[6, sc], ip[sc])
            action = np.asarray(policy(ctx), dtype=np.int64)
            w[sc], t[sc], wo[sc] = rider.scooter(w[sc], t[sc], wo[sc], action, intention, u[2:5, sc])
            wt[sc], wo_b[sc] = batch.scooter_step(cm, b, wo_b[sc], action, stated, kernels, ip[sc])
            ip[sc] = batch.next_context(cm, ip[sc], stated)
            yielded[sc] = action == YIELD
            acc["du"][sc] += _utility(cfg.objective, w[sc], t[sc], wo[sc], yielded[sc], cfg.yield_cost)
            acc["decisions"][sc] += 1
            acc["yields"][sc] += action == YIELD
        live = kind != batch.PAD
        if cfg.report_probability > 0:
            rep = np.flatnonzero(live & (u[7] < cfg.report_probability))
            if len(rep):
                rw = report_values(w[rep], matrix, u[8, rep])
                rt = report_values(t[rep], matrix, u[9, rep])
                wt[rep] = batch.condition_on_reports(wt[rep], rw, rt, matrix)
        lv = live.astype(float)
        acc["w"] += lv * BIN_VALUES[w]
        acc["t"] += lv * BIN_VALUES[t]
        acc["wo"] += lv * BIN_VALUES[wo]
        acc["u"] += lv * _utility(cfg.objective, w, t, wo, yielded, cfg.yield_cost)
        acc["events"] += lv
    return _metrics(acc, w, t, wo)


def _metrics(acc: dict, w, t, wo) -> dict[str, np.ndarray]:
    """Per-trip metrics of one chunk from its accumulators and final true bins."""
    ev = np.where(acc["events"] > 0, acc["events"], np.nan)
    return {
        "mean_w": acc["w"] / ev,
        "mean_t": acc["t"] / ev,
        "mean_wo": acc["wo"] / ev,
        "end_w": BIN_VALUES[w],
        "end_t": BIN_VALUES[t],
        "end_wo": BIN_VALUES[wo],
        "yield_rate": np.where(acc["decisions"] > 0, acc["yields"] / np.maximum(acc["decisions"], 1), np.nan),
        "utility": acc["u"] / ev,
        "decision_utility": np.where(acc["decisions"] > 0, acc["du"] / np.maximum(acc["decisions"], 1), np.nan),
        "prompts": acc["prompts"],
    }


def simulate_trips(
    model: WBTModel, names, cfg: SimulationConfig, bar=None, metrics=METRICS, prompt_values: dict | None = None
) -> dict[str, dict[str, np.ndarray]]:
    """Per-trip ``metrics`` (arrays of length ``cfg.trips``) of every named policy; besides
    :data:`METRICS`, ``decision_utility`` (the objective's utility after each scooter decision,
    mean over the trip's decisions) and ``prompts`` (questions asked in the trip).
    ``prompt_values``: a question-value cache shared with other runs (:class:`.prompting.Prompter`)."""
    cm = CompiledModel.from_model(model)
    rider = GenerativeRider.from_model(model)
    matrix = ReportLikelihood(cfg.report_sd_bins).matrix()
    plan = cfg.planning()
    out = {}
    for name in names:
        policy = make_policy(name, cm, cfg.objective, cfg.yield_cost, plan)
        prompter = (
            None
            if cfg.prompting is None
            else Prompter(
                cm,
                cfg.prompting,
                cfg.objective,
                cfg.yield_cost,
                _plan_of(name, plan),
                cfg.report_sd_bins,
                prompt_values,
            )
        )
        parts = []
        for c, lo in enumerate(range(0, cfg.trips, cfg.chunk)):
            n = min(cfg.chunk, cfg.trips - lo)
            parts.append(_chunk(cm, rider, policy, cfg, lo, n, c, matrix, prompter))
            if bar is not None:
                bar.update(n)
        out[name] = {m: np.concatenate([p[m] for p in parts]) for m in metrics}
    return out


def _plan_of(name: str, plan: Planning) -> Planning:
    """The planning a policy decides with, which its questions are valued under (H = 1 but for look-ahead)."""
    if name.startswith("lookahead-h") and name[11:].isdigit():
        return replace(plan, horizon=int(name[11:]))
    return Planning()


def progress_bar(total: int, enabled: bool, desc: str):
    """A bar counting simulated trips (None: not asked for, or no tqdm)."""
    return optional_bar(total, enabled, desc, "trip", unit_scale=True)


def simulate(model: WBTModel, names, cfg: SimulationConfig) -> dict:
    """Summaries per policy (mean and 95 % interval over trips) plus paired comparisons.

    ``gap_to_oracle``: oracle's utility per event minus the policy's (paired per trip);
    ``lookahead_vs_cim``: the look-ahead policy minus the CIM under the same objective.
    """
    names = list(dict.fromkeys(list(names) + ["oracle"]))
    bar = progress_bar(cfg.trips * len(names), cfg.progress, "wbt simulate")
    metrics = METRICS if cfg.prompting is None else METRICS + ("prompts",)  # questions per trip, with prompting
    per_trip = simulate_trips(model, names, cfg, bar, metrics)
    if bar is not None:
        bar.close()
    oracle_u = per_trip["oracle"]["utility"]
    policies = {}
    for name in names:
        m = per_trip[name]
        summary = {k: interval(m[k]) for k in metrics}
        summary["gap_to_oracle"] = interval(oracle_u - m["utility"])
        policies[name] = summary
    comparisons = {}
    cim_name = f"cim-{cfg.objective}"
    for name in names:
        if name.startswith("lookahead-h") and cim_name in per_trip:
            comparisons[f"{name} - {cim_name}"] = interval(per_trip[name]["utility"] - per_trip[cim_name]["utility"])
    return {"policies": policies, "comparisons": comparisons, "config": describe_config(cfg)}


def describe_config(cfg: SimulationConfig) -> dict:
    return {
        "trips": cfg.trips,
        "events": cfg.n_events(),
        "contributors": cfg.contributors.describe(),
        "p_robot_yield": cfg.p_robot_yield,
        "intentions": "stated" if cfg.intentions_stated else "not stated",
        "report_probability": cfg.report_probability,
        "report_sd_bins": cfg.report_sd_bins,
        "objective": cfg.objective,
        "yield_cost": cfg.yield_cost,
        "horizon": cfg.horizon,
        "planning": cfg.planning().describe(),
        "seed": cfg.seed,
    } | ({} if cfg.prompting is None else {"prompting": cfg.prompting.describe()})


def cost_sweep(
    model: WBTModel,
    costs,
    cfg: SimulationConfig,
    reference=("always-yield", "always-unyield", "follow-intention"),
    lookahead: bool = False,
) -> list[dict]:
    """The trade-off CIM (and, with ``lookahead``, the look-ahead of ``cfg.horizon``) at each yield cost C.

    One row per (C, policy): means over trips of w, wO, t, the yield rate, and the utility
    w + wO - C per yield; reference rules (independent of C) get one row at each C as well so
    the CSV is one table.  Common random numbers across C, so the curve is smooth.
    """
    costs = [float(c) for c in costs]
    names = ["cim-tradeoff"] + ([f"lookahead-h{cfg.horizon}"] if lookahead and cfg.horizon > 1 else [])
    bar = progress_bar(cfg.trips * (len(costs) * len(names) + len(reference)), cfg.progress, "wbt simulate sweep")
    ref = simulate_trips(model, reference, replace(cfg, objective="tradeoff", yield_cost=0.0), bar)
    rows = []
    for c in costs:
        got = simulate_trips(model, names, replace(cfg, objective="tradeoff", yield_cost=c), bar)
        for name, m in list(got.items()) + list(ref.items()):
            s = {k: interval(m[k]) for k in ("mean_w", "mean_wo", "mean_t", "yield_rate")}
            utility = m["mean_w"] + m["mean_wo"] - c * m["yield_rate"] * _decision_share(cfg)
            rows.append(
                {
                    "yield_cost": c,
                    "policy": name,
                    "mean_w": s["mean_w"]["mean"],
                    "mean_w_ci_low": s["mean_w"]["ci_low"],
                    "mean_w_ci_high": s["mean_w"]["ci_high"],
                    "mean_wo": s["mean_wo"]["mean"],
                    "mean_wo_ci_low": s["mean_wo"]["ci_low"],
                    "mean_wo_ci_high": s["mean_wo"]["ci_high"],
                    "mean_t": s["mean_t"]["mean"],
                    "yield_rate": s["yield_rate"]["mean"],
                    "utility_per_event": float(np.nanmean(utility)),
                }
            )
    if bar is not None:
        bar.close()
    return rows


def _decision_share(cfg: SimulationConfig) -> float:
    """Expected share of events that are scooter decisions (converts yield rate to cost per event)."""
    con = cfg.contributors
    if con.mode == "alternating":
        k = cfg.n_events()
        return (k // 2 if con.first == "robot" else (k + 1) // 2) / k
    if con.mode == "random":
        return con.p_scooter
    kinds = con.fixed_kinds()
    acting = kinds[kinds != batch.PAD]
    return float(np.mean(acting == batch.SCOOTER)) if len(acting) else 0.0

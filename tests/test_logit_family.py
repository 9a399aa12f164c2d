"""The ``logit`` CPD families: the fit is the penalised maximum-likelihood logistic regression
(checked against a direct scipy fit and against known coefficients), the table it yields is
exactly what the filter predicts (the engine's kernel and the fold kernels), and the pooled fit
is the logistic baseline's one-step model."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pandas", reason="pandas (optional group 'fit') is not installed")
from scipy.optimize import minimize  # noqa: E402
from scipy.special import log_softmax, softmax  # noqa: E402

from wbt_ros.engine.kernels import N_JOINT, CompiledModel  # noqa: E402
from wbt_ros.fitting.crossval.fold_kernels import compile_folds  # noqa: E402
from wbt_ros.fitting.estimators import families as FAM  # noqa: E402
from wbt_ros.fitting.estimators.family_tables import expand_table, fit_tables  # noqa: E402
from wbt_ros.fitting.estimators.logit_family import (  # noqa: E402
    LOGIT_PSEUDO,
    fit_logit,
    fit_pooled,
    logit_design,
    logit_tables,
)
from wbt_ros.model import load_model  # noqa: E402
from wbt_ros.model.definition import WIDE_SPECS, CPDSpec, card  # noqa: E402
from wbt_ros.model.model_file import WBTModel, model_from_dict  # noqa: E402
from wbt_ros.paths import DEFAULT_MODEL  # noqa: E402

R_W = WIDE_SPECS[("r_dbn", "w[k]")]
BASELINE_PARENTS = ("w[k-1]", "al[k]", "t[k-1]", "aR[k]")


def _direct_fit(x: np.ndarray, counts: np.ndarray, lam: float) -> np.ndarray:
    """The same objective minimised by scipy (BFGS): sum N log softmax + 0.5 lam |coef|^2, intercepts free."""
    u, k = counts.shape
    xd = np.hstack([x, np.ones((u, 1))])
    pen = np.ones(xd.shape[1])
    pen[-1] = 0.0

    def f(v):
        th = v.reshape(xd.shape[1], k)
        z = xd @ th
        lp = log_softmax(z, axis=1)
        p = np.exp(lp)
        grad = xd.T @ (counts.sum(axis=1, keepdims=True) * p - counts) + lam * pen[:, None] * th
        return -(counts * lp).sum() + 0.5 * lam * (pen[:, None] * th**2).sum(), grad.reshape(-1)

    res = minimize(f, np.zeros(xd.shape[1] * k), jac=True, method="BFGS", options={"gtol": 1e-9, "maxiter": 5000})
    return softmax(xd @ res.x.reshape(xd.shape[1], k), axis=1).T  # (K, U)


def test_the_fit_recovers_known_coefficients_and_equals_a_direct_scipy_fit():
    rng = np.random.default_rng(3)
    parents = ("t[k-1]", "aO[k]")
    x = logit_design(parents)
    assert x.shape == (12, 8)  # 6 + 2 indicators, no joint condition without both aR and al
    truth = rng.normal(0.0, 1.0, size=(x.shape[1] + 1, 6))
    p_true = softmax(np.hstack([x, np.ones((12, 1))]) @ truth, axis=1)  # (U, K)
    counts = np.stack([rng.multinomial(3000, p) for p in p_true], axis=1)[None].astype(float)  # (1, K, U)
    theta = fit_logit(counts, parents, lam=1e-3)
    fitted = logit_tables(theta, parents, 6)[0]
    assert np.abs(fitted - p_true.T).max() < 0.03  # known coefficients: the probabilities come back
    small = np.stack([rng.multinomial(15, p) for p in p_true], axis=1).astype(float)  # sparse: the penalty matters
    ours = logit_tables(fit_logit(small[None], parents, lam=1.0), parents, 6)[0]
    # the same objective, the family's pseudo-count per class included
    np.testing.assert_allclose(ours, _direct_fit(x, small.T + LOGIT_PSEUDO / len(x), 1.0), atol=2e-5)
    assert np.allclose(ours.sum(axis=0), 1.0)


def test_a_logit_candidate_compiles_into_a_wide_table_constant_along_the_parents_it_drops():
    rng = np.random.default_rng(4)
    counts = rng.integers(0, 4, size=(3, int(np.prod(R_W.tensor_shape)))).astype(float)
    cand = FAM.Candidate("logit", BASELINE_PARENTS, "l2", 1.0)
    tables, theta = fit_tables(counts, R_W, cand)
    assert tables.shape == (3, *R_W.tensor_shape) and theta.shape[0] == 3
    np.testing.assert_allclose(tables.sum(axis=1), 1.0, atol=1e-12)
    # t[k] (axis 4 with the fold axis) is not among the candidate's parents: constant along it
    assert np.array_equal(tables, np.broadcast_to(tables[:, :, :, :, :1], tables.shape))


def _wide_model(p_w_r: np.ndarray, p_t_r: np.ndarray) -> WBTModel:
    base = load_model(DEFAULT_MODEL)
    cpds = {s: {v: np.array(t) for v, t in d.items()} for s, d in base.cpds.items()}
    cpds["r_dbn"]["w[k]"] = p_w_r
    cpds["r_dbn"]["t[k]"] = p_t_r
    return WBTModel(cpds=cpds, metadata={}, families={})


def test_the_filter_predicts_exactly_the_logistic_probabilities():
    rng = np.random.default_rng(5)
    wide_t = WIDE_SPECS[("r_dbn", "t[k]")]
    counts_w = rng.integers(0, 5, size=(1, int(np.prod(R_W.tensor_shape)))).astype(float)
    counts_t = rng.integers(0, 5, size=(1, int(np.prod(wide_t.tensor_shape)))).astype(float)
    p_w, theta = fit_tables(counts_w, R_W, FAM.Candidate("logit", BASELINE_PARENTS, "l2", 1.0))
    p_t, _ = fit_tables(counts_t, wide_t, FAM.Candidate("logit", wide_t.parents, "l2", 1.0))
    model = model_from_dict(_wide_model(p_w[0], p_t[0]).to_dict())  # through the model file's checks
    assert model.spec("r_dbn", "w[k]") == R_W and model.schema_version == 2
    cm = CompiledModel.from_model(model)
    xd = np.hstack([logit_design(BASELINE_PARENTS), np.ones((len(logit_design(BASELINE_PARENTS)), 1))])
    logistic = softmax(xd @ theta[0], axis=1)  # (configs of w[k-1], al, t[k-1], aR; last fastest), K
    for a in range(2):
        for al in range(2):
            kernel = cm.r_joint[a, al].reshape(6, 6, 6, 6)  # (w, t) -> (w', t')
            predicted_w = kernel.sum(axis=3)  # the filter's one-step P(w' | w, t, a, al)
            for w in range(6):
                for t in range(6):
                    row = ((w * 2 + al) * 6 + t) * 2 + a
                    np.testing.assert_allclose(predicted_w[w, t], logistic[row], rtol=1e-12, atol=1e-15)
    folds = compile_folds(
        {
            **{("initial", v): model.tensor("initial", v)[None] for v in ("t[k-1]", "w[k-1]")},
            **{
                (s, v): model.tensor(s, v)[None]
                for s in ("r_dbn", "o_dbn")
                for v in ("i[k]", "t[k]", "w[k]")
                if (s, v) != ("o_dbn", "i[k]")
            },
        }
    )
    assert np.array_equal(folds.r_joint[0], cm.r_joint) and np.array_equal(folds.o_joint[0], cm.o_joint)
    assert cm.r_joint.shape == (2, 2, N_JOINT, N_JOINT)


def test_widening_a_paper_table_leaves_its_kernel_bit_for_bit():
    model = load_model(DEFAULT_MODEL)
    cpds = {s: {v: np.array(t) for v, t in d.items()} for s, d in model.cpds.items()}
    for (section, variable), wide in WIDE_SPECS.items():
        spec = model.spec(section, variable)
        cpds[section][variable] = np.ascontiguousarray(
            expand_table(model.tensor(section, variable).reshape(1, spec.card, -1), wide, spec.parents)[0]
        )
    widened = CompiledModel.from_model(WBTModel(cpds=cpds, metadata={}, families={}))
    paper = CompiledModel.from_model(model)
    assert np.array_equal(widened.r_joint, paper.r_joint) and np.array_equal(widened.o_joint, paper.o_joint)


def test_the_pooled_fit_is_one_regression_on_both_networks():
    rng = np.random.default_rng(6)
    parents = FAM.POOLED_LOGIT["w[k]"]
    u_r = int(np.prod([card(p) for p in parents["r_dbn"]]))
    u_o = int(np.prod([card(p) for p in parents["o_dbn"]]))
    c_r = rng.integers(0, 3, size=(2, 6, u_r)).astype(float)
    c_o = rng.integers(0, 3, size=(2, 6, u_o)).astype(float)
    p_r, p_o, theta = fit_pooled(c_r, c_o, "w[k]", lam=1.0)
    assert p_r.shape == (2, 6, u_r) and p_o.shape == (2, 6, u_o)
    # the scooter row (w, al, t, aR) and the robot row (w, aO, t) differ only in the condition
    # coefficients: the log-odds of class 1 vs 0 differ by exactly those
    w, t = 2, 4
    r_row = ((w * 2 + 1) * 6 + t) * 2 + 1  # al = 1, aR = 1 -> condition 3
    o_row = (w * 2 + 0) * 6 + t  # aO = 0 -> condition 4
    lo_r = np.log(p_r[0, 1, r_row] / p_r[0, 0, r_row])
    lo_o = np.log(p_o[0, 1, o_row] / p_o[0, 0, o_row])
    th = theta[0]
    assert lo_r - lo_o == pytest.approx((th[12 + 3, 1] - th[12 + 3, 0]) - (th[12 + 4, 1] - th[12 + 4, 0]), abs=1e-9)


def test_a_candidate_the_filter_cannot_carry_is_refused():
    from wbt_ros.fitting.selection import cpd_selection as SEL

    spec = CPDSpec("w[k]", ("w[k-1]", "aO[k]", "t[k]"))
    with pytest.raises(ValueError, match="not carried by the filter"):
        SEL.candidate_spec("o_dbn", spec, FAM.Candidate("logit", ("w[k-1]", "ip[k]"), "l2", 1.0))
    assert (
        SEL.candidate_spec("o_dbn", spec, FAM.Candidate("logit", ("w[k-1]", "t[k-1]"), "l2", 1.0))
        == WIDE_SPECS[("o_dbn", "w[k]")]
    )


def test_a_chosen_logit_pooled_cpd_is_written_loaded_and_compiled(tmp_path):
    from wbt_ros.fitting.data.event_arrays import EventArrays
    from wbt_ros.fitting.data.synthetic import sample_event_log
    from wbt_ros.fitting.selection import cpd_selection as SEL
    from wbt_ros.model.model_file import save_model

    paper = load_model(DEFAULT_MODEL)
    ev = EventArrays.from_log(sample_event_log(paper, 40, np.random.default_rng(7)))
    choices = {f"{sec}/{spec.variable}": SEL.paper_candidate(sec, spec) for sec, _, spec in SEL.TARGETS}
    pooled = FAM.logit_candidates("r_dbn", "w[k]", penalties=(1.0,))[-1]
    assert pooled.family == "logit_pooled"
    choices["r_dbn/w[k]"] = pooled
    model = SEL.fit_chosen(ev, choices, paper)
    assert model.spec("r_dbn", "w[k]") == R_W
    assert model.families["r_dbn/w[k]"]["parameters"]["features"][-1] == "intercept"
    path = save_model(model, tmp_path / "wide.yaml")
    again = load_model(path)
    np.testing.assert_allclose(again.tensor("r_dbn", "w[k]"), model.tensor("r_dbn", "w[k]"), rtol=1e-12)
    cm = CompiledModel.from_model(again)
    np.testing.assert_allclose(cm.r_joint.sum(axis=3), 1.0, atol=1e-9)  # every kernel row a distribution


def test_chord_fit_of_many_folds_equals_each_fold_fitted_alone():
    """The batched fit (pooled start, chord steps with its Hessian, :func:`fit_folds`) ends where a
    plain Newton fit of each fold from zero ends, at the selection's tolerance: tables within 1e-6."""
    from wbt_ros.fitting.estimators.family_tables import FIT_TOL
    from wbt_ros.fitting.estimators.logistic_solver import fit_logistic_folds

    rng = np.random.default_rng(9)
    parents = BASELINE_PARENTS
    x = logit_design(parents)
    p_true = softmax(rng.normal(0.0, 0.8, size=(len(x), 6)), axis=1)
    total = rng.poisson(3.0, size=len(x))
    counts = np.stack([rng.multinomial(m, p) for m, p in zip(total, p_true)]).astype(float)  # (U, K)
    folds = np.stack([counts * (rng.random((len(x), 1)) < 0.8) for _ in range(12)])  # (F, U, K)
    by_fold = np.swapaxes(folds, 1, 2)  # (F, K, U): fit_logit's layout
    for lam, warm in ((0.3, None), (1.0, "previous")):
        start = fit_logit(by_fold, parents, 0.3, tol=FIT_TOL) if warm else None
        theta = fit_logit(by_fold, parents, lam, start, tol=FIT_TOL)
        rows = folds + LOGIT_PSEUDO / len(x)
        alone = np.concatenate([fit_logistic_folds(x, rows[f : f + 1], c=1.0 / lam, tol=1e-13) for f in range(12)])
        np.testing.assert_allclose(logit_tables(theta, parents, 6), logit_tables(alone, parents, 6), atol=1e-6)

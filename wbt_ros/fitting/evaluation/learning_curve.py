"""Held-out metrics against the number of training riders: is a target out of reach of the data?

For each size ``n`` (a fraction of the riders), random subsets of ``n`` riders are evaluated with
the same grouped cross-validation as ``wbt evaluate`` (so the models train on 4/5 of ``n``),
for the selected families, the logistic regression and persistence.  A gap that shrinks with
``n`` says "more riders would close it"; a flat gap says the model class, not the sample size,
is the limit.
"""

from __future__ import annotations

import numpy as np

from .evaluate import EvaluationConfig, evaluate

FRACTIONS = (0.25, 0.5, 0.75, 1.0)
METRICS = (
    ("wellbeing", "log_loss"),
    ("wellbeing", "accuracy"),
    ("trust", "log_loss"),
    ("trust", "accuracy"),
    ("intention", "log_loss"),
    ("intention", "accuracy"),
)
METHODS = ("selected", "logistic", "persistence")


def learning_curve(
    df, choices: dict, fractions=FRACTIONS, subsets: int = 3, repeats: int = 4, folds: int = 5, seed: int = 0
) -> list[dict]:
    """Rows ``{riders, train_riders, method, target, metric, mean, sd}`` (one-step metrics)."""
    riders = np.array(sorted(df["participant"].unique()))
    rng = np.random.default_rng(seed)
    store: dict = {}
    sizes = []
    for frac in fractions:
        n = max(folds * 2, int(round(frac * len(riders))))
        sizes.append(n)
        for _ in range(subsets if n < len(riders) else 1):
            pick = rng.choice(riders, size=n, replace=False) if n < len(riders) else riders
            sub = df[df["participant"].isin(pick)]
            res = evaluate(
                sub, EvaluationConfig(folds=folds, repeats=repeats, seed=int(rng.integers(1 << 30)), selected=choices)
            )
            for target, metric in METRICS:
                values = {
                    "selected": res["selected"]["one_step"].get(target, {}).get(metric),
                    "logistic": res["baselines"]["logistic"]["one_step"].get(target, {}).get(metric),
                    "persistence": res["baselines"]["persistence"]["one_step"].get(target, {}).get(metric),
                }
                for method, v in values.items():
                    if v is not None:
                        store.setdefault((n, method, target, metric), []).append(v["mean"])
    rows = []
    for (n, method, target, metric), values in sorted(store.items(), key=lambda kv: kv[0]):
        rows.append(
            {
                "riders": n,
                "train_riders": int(round(n * (folds - 1) / folds)),
                "method": method,
                "target": target,
                "metric": metric,
                "mean": float(np.mean(values)),
                "sd": float(np.std(values)),
                "subsets": len(values),
            }
        )
    return rows

"""The baselines the model is scored against, on the same folds and events: persistence and
majority (``simple``), logistic regression (``logistic``, solved by ``estimators.logistic_solver``), Beta reputation
(``beta_reputation``); their inputs (``features``), the prediction store (``store``) and the
driver that fits them fold by fold (``held_out``)."""

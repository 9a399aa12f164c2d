"""Offline data, fitting and statistics (pandas, scipy; pgmpy imported lazily inside fit.py).

Data and fitting (see docs/fitting.md, "Data and fitting"):

* ``study_data``  -- the 2023 study CSV -> tidy event log (``load_study``, ``load_events``);
* ``event_log``   -- the tidy event log format: read / validate / write, ``EventLogError``;
* ``transitions`` -- tidy log -> training tables named as the model's nodes, the first-event
  and other-road-user (``wO``) assumptions, comparison with the authors' ``wO`` proxy;
* ``fit``         -- ``fit_model`` (pgmpy BayesianEstimator), ``fit_counts`` (numpy),
  ``log_likelihood`` (held-out), ``prior_cross_validation``;
* ``stats``       -- the paper's Welch t-tests and correlation.

Nothing here is imported by the engine or the node.
"""

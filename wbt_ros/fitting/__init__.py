"""The offline side: study data, fitting, selection, evaluation, off-policy evaluation, the report.

Grouped by concept (as pgmpy groups ``models``, ``estimators``, ``metrics``), lowest layer first;
a module imports only from its own subpackage and the ones before it here
(``tests/test_fitting_imports.py``):

* :mod:`.data`        -- the study CSV and tidy event logs, as frames and as arrays; synthetic logs;
* :mod:`.estimators`  -- training tables, Bayesian estimation (pgmpy, counts), structures, CPD families;
* :mod:`.crossval`    -- grouped folds, per-fold models and kernels, held-out predictions, metrics;
* :mod:`.baselines`   -- persistence, majority, logistic regression, Beta reputation;
* :mod:`.paper`       -- the paper's reported figures, its accuracy protocol, its significance tests;
* :mod:`.selection`   -- structure x family x prior selection (``wbt select``);
* :mod:`.evaluation`  -- the repeated cross-validation of ``wbt evaluate``;
* :mod:`.off_policy`  -- off-policy evaluation on the study (``wbt off-policy``);
* :mod:`.report`      -- ``wbt report``: docs/REPRODUCTION.md, its template and figures.

No ``__init__.py`` here imports anything: importing a light module (``data.event_log``, which
``wbt`` commands without the 'fit' extra use) must not load pandas or matplotlib.  Import each
public name from its module (the table in docs/fitting.md, "Where the code lives").  Nothing
here is imported by the engine or the node.
"""

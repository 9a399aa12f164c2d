"""Participant-grouped cross-validation: folds (``folds``), per-fold models and engine kernels
(``fold_models``, ``fold_kernels``), held-out predictions (``predictions``, ``one_step``,
``open_loop``), per-event metrics (``metrics``) and their summary over repeats (``scoring``)."""

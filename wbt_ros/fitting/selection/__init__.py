"""Model selection on held-out riders: structure x family x prior, CPD by CPD
(``cpd_selection``, ``wbt select``), and the held-out log-likelihood of the paper's structures
and their alternatives (``structure_loglik``)."""

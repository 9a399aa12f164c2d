"""CPDs from data: training tables (``transitions``), Bayesian estimation with pgmpy and with
counts (``fit``), two-slice structures, count tables and priors (``structures``), the
parsimonious CPD families (``families``, ``parametric``, ``family_tables``) and the authors'
fitted utility (``fitted_utility``)."""

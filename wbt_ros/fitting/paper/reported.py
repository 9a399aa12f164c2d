"""The figures the IJCAI-25 paper reports for its fitted DBNs (what our evaluation is set beside).

Written once here; ``evaluation.evaluate`` and ``selection.structure_loglik`` record them in the
evaluation result (``.paper`` keys) and ``report.text`` prints them.  The significance tests' figures
live with the tests in :mod:`.stats`.
"""

from __future__ import annotations

#: Authors' protocol accuracy (a histogram match, see :mod:`.protocol`), as fractions.
PAPER_ACCURACY = {"wellbeing": 0.77, "trust": 0.67, "intention": 0.95}

#: 5-fold cross-validated log-likelihood (nats) of the paper's structures, per network.
PAPER_LOGLIK = {"r_dbn": -2854.90, "o_dbn": -2698.20}

#: Informed Decision Making (Fig. 6): with w[k-1] known and U = w the scooter unyields only when
#: w[k-1] <= this value.
PAPER_LOW_WELLBEING_UNYIELD = 0.18
#: Trade-off U = w + wO - C with no evidence: yield for C below this cost, unyield above.
PAPER_TRADEOFF_COST = 0.2
#: Trade-off with w[k-1] known: mostly yield up to ~the first value; between the two, unyield
#: unless w is very high.
PAPER_TRADEOFF_BAND = (0.2, 0.4)

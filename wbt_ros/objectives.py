"""What a recommendation can maximise: the decision rule's objectives, by name.

The utilities behind each name are in :mod:`wbt_ros.engine.decision`, which re-exports
``OBJECTIVES``.  The names live in this leaf module (standard library only) so the command
line can offer them as ``--objective`` choices without importing numpy and the engine, which
would add about half a second to every ``wbt --help``.
"""

from __future__ import annotations

#: ``wellbeing``: U = w[k]; ``trust``: U = t[k]; ``tradeoff``: U = w[k] + wO[k] - C when yielding.
OBJECTIVES = ("wellbeing", "trust", "tradeoff")

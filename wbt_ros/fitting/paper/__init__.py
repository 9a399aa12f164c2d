"""What the IJCAI-25 paper reports and how it measured it: its figures (``reported``), its accuracy
protocol re-implemented (``protocol``) and its significance tests recomputed (``stats``)."""

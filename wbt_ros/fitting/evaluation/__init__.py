"""Held-out evaluation of the model and its baselines (``evaluate``, ``wbt evaluate``), its text
(``summary``) and learning curves (``learning_curve``)."""

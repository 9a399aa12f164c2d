"""Offline data, fitting and statistics (pandas, scipy; pgmpy imported lazily inside fit.py)."""

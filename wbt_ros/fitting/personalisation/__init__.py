"""Per-rider personalisation measured offline: on the study (``study.py``), held out by rider."""

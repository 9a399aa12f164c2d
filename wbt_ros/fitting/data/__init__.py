"""Study data and tidy event logs: the study CSV as a log (``study_data``), the log format
(``event_log``), a log as integer arrays (``event_arrays``), logs sampled from a model
(``synthetic``) and many logs through the batched filter (``batch_log``)."""

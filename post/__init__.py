"""Post-processing of results: rattle metrics (``metrics``) and the report of a run
(``report``). It reads what the framework (:mod:`rattle.core`) writes and imports nothing
that imports it."""

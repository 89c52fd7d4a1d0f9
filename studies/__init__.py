"""Design studies: the study file (``study``), its execution on dask or a process pool
(``execution``), the archive (``archive``), running a study (``sweep``) and its report
(``report``). Built on :mod:`rattle.core` and :mod:`rattle.post`; neither imports it."""

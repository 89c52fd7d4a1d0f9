"""The size limit of a study, apart from the study machinery (the ``rattle`` parser names it
at every start-up)."""

#: most runs a study may have unless allowed more (load_study's max_runs, --max-runs)
MAX_RUNS = 100_000

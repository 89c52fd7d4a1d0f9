"""The ``rattle sweep`` subcommand's arguments, apart from the sweep itself: the parser of
every ``rattle`` command is built at start-up, and importing the sweep machinery for it
cost every command 20 ms."""
from ..core.args import count
from .limits import MAX_RUNS


def _run_sweep(args):
    from ..core.collector import startup_done
    from .sweep import cmd_sweep

    startup_done()
    return cmd_sweep(args)


EXIT_CODES = ("Exit codes: 0 all runs ok; 1 some runs failed (the model's error: the archive "
              "is complete all the same) or were lost (a worker process died: the archive "
              "stays ARCHIVE.h5.part and --resume runs them again); 2 bad input (nothing "
              "is run); 130 interrupted by Ctrl-C, 143 terminated by SIGTERM (kill): the "
              "workers are stopped at once, the finished runs are in ARCHIVE.h5.part and "
              "--resume continues.")


#: the most runs --max-runs may allow: the design points are built in memory before the
#: first run (1e7 points of a few parameters are about a gigabyte)
MAX_RUNS_ALLOWED = 10_000_000
#: the most worker processes --workers may ask for
MAX_WORKERS = 1024


def add_parser(subparsers):
    """Add the ``sweep`` subcommand to an argparse subparsers object."""
    p = subparsers.add_parser(
        "sweep", help="run a parameter study (grid, list or Latin hypercube) into one archive",
        description="Run every run of a study file in parallel and write one HDF5 archive "
                    "(summary table, optional time series). " + EXIT_CODES)
    p.add_argument("study", metavar="STUDY.yaml", help="study file")
    p.add_argument("-o", "--output", metavar="ARCHIVE.h5",
                   help="archive (HDF5); default STUDYNAME.h5 in the working directory (the "
                        "study's name made a safe file name)")
    p.add_argument("--workers", type=count("worker processes", 1, MAX_WORKERS), metavar="N",
                   help="worker processes (default: one per core)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="address of an existing dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted study: run only the missing and the lost "
                        "runs")
    p.add_argument("--max-runs", type=count("runs", 1, MAX_RUNS_ALLOWED), metavar="N",
                   help=f"allow a study of more than {MAX_RUNS:,} runs (design points x "
                        f"ensemble size; at most {MAX_RUNS_ALLOWED:,}); larger studies are "
                        f"refused before anything runs")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar, no messages")
    p.add_argument("--no-dask", action="store_true",
                   help="run on a local process pool instead of dask.distributed")
    p.add_argument("--strict", action="store_true",
                   help="every plausibility warning is an error (exit 2, nothing runs): a "
                        "value outside its parameter's typical range in the base model, "
                        "its set: or any value of the design")
    p.set_defaults(func=_run_sweep)
    return p

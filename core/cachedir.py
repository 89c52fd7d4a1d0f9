"""Where rattle keeps what it computes once per machine: ``$RATTLE_CACHE_DIR``, else
``~/.cache/rattle`` (generated systems, loop modules, unit conversions). numba keeps its
machine code next to each generated module (or in ``$NUMBA_CACHE_DIR``)."""
import os
from pathlib import Path


def cache_root():
    return Path(os.environ.get("RATTLE_CACHE_DIR") or Path.home() / ".cache" / "rattle")

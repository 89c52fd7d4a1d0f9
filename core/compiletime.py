"""How long a compile will take, for the notice a run prints before it compiles.

A run compiles what this machine has not compiled before: each block kernel new to it
(once per kernel and machine), the model's rhs and clearance function (once per layout:
their text does not grow with the number of blocks of a type, see
:mod:`rattle.core.callsites`) and the integration loop (once per machine, in a second
process meanwhile). The estimate adds the system's parts and takes the longer of it and
the loop (they compile side by side), with numba's own start::

    T = factor * (max(loop, kernels * t_kernel + t_rhs + lines * t_line) + t_start)

with the times of a 2-core machine (:data:`SECONDS`) and ``factor`` this machine's ratio of
measured to estimated compiles, learnt from each compile (kept in the cache directory).
"""
import json
import os

from .cachedir import cache_root

#: seconds of each part on the 2-core machine rattle is developed on (numba 0.6x): a kernel
#: 0.3-0.8 s (mostly numba's typing), the rhs 1 s and 2 ms per line of its text, the loop
#: 5.3-6.2 s, numba's start 0.6 s
SECONDS = {"kernel": 0.45, "rhs": 1.0, "line": 0.002, "loop": 6.0, "start": 0.6}


def _record():
    """The file that keeps this machine's factor."""
    return cache_root() / "compile_times.json"


def factor():
    """This machine's measured / estimated compile time (1 until it has compiled)."""
    try:
        value = float(json.loads(_record().read_text())["factor"])
    except (OSError, ValueError, KeyError, TypeError):
        return 1.0
    return min(max(value, 0.25), 4.0)


def base_estimate(kernels, lines, system_new, loop_new):
    """Seconds on the reference machine: ``kernels`` new kernels, an rhs text of
    ``lines`` lines (if ``system_new``), the loop (if ``loop_new``)."""
    s = SECONDS
    system = kernels * s["kernel"] + (s["rhs"] + lines * s["line"] if system_new else 0.0)
    return max(s["loop"] if loop_new else 0.0, system) + s["start"]


def learn(estimated, measured):
    """Fold one compile's measured seconds (against its base estimate) into the factor."""
    if estimated <= 0 or measured <= 0:
        return
    ratio = min(max(measured / estimated, 0.25), 4.0)
    new = ratio if not _record().exists() else 0.5 * factor() + 0.5 * ratio
    try:
        tmp = _record().with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"factor": new}))
        os.replace(tmp, _record())
    except OSError:
        pass  # a read-only cache: the estimate stays the reference machine's


def describe(kernels, dofs, system_new, loop_new, seconds):
    """The notice: what is compiled and about how long it takes."""
    parts = [f"{kernels} block kernel{'s' if kernels != 1 else ''}"] if kernels else []
    if system_new:
        parts.append(f"the system of {dofs} DOF")
    if loop_new:
        parts.append("the integration loop")
    if not parts:  # all in the caches: a slow load, not a compile
        return "loading the compiled system from the cache"
    what = ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]
    return (f"compiling {what}, new to this machine: about {max(round(seconds), 1)} s "
            f"(later runs load them from the cache)")

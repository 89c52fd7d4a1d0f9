"""Test plugin for the sweep's reliability tests: a block that harms the worker loading it.

``worker_hazard`` has one flange and applies no torque. At model load, with

- ``die: 1`` it kills the process (SIGKILL to itself, as the kernel's OOM killer would);
- ``stall: T`` it sleeps T seconds (a worker busy with a long run),

but only in a child process (a sweep worker: never the test process, nor the sweep's client,
which loads the base model and compiles it) and only while the environment variable
``RATTLE_TEST_WORKER_HAZARDS`` is ``1``. Workers inherit the environment when they start: a
test unsets it to let ``--resume`` finish the runs quickly.
"""
import multiprocessing
import os
import signal
import time

from rattle.core.block import Block, Flange, Param
from rattle.core.jit import jit


@jit
def worker_hazard_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    tau[ports[0]] += 0.0
    e[0] = 0.0
    e[1] = 0.0
    e[2] = 0.0


class WorkerHazard(Block):
    name = "worker_hazard"
    summary = "Kills or stalls the sweep worker that loads it (test plugin)."
    ports = (Flange("flange", "any body"),)
    params = (Param("die", "1", "1: kill the worker process at model load", 0.0),
              Param("stall", "s", "sleep this long at model load", 0.0))
    kernel = worker_hazard_kernel

    @classmethod
    def resolve(cls, values):
        if (multiprocessing.parent_process() is not None
                and os.environ.get("RATTLE_TEST_WORKER_HAZARDS") == "1"):
            if values.get("die") == 1:
                os.kill(os.getpid(), signal.SIGKILL)
            if values.get("stall"):
                time.sleep(float(values["stall"]))
        return values

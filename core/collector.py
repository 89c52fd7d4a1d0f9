"""The garbage collector held off during a command's start-up (see ``rattle.cli.console``).

A command's start-up (importing numba, numpy and networkx, reading the model) makes over a
hundred thousand objects that live as long as the process; the collector's passes over them
cost 0.08 s of a warm run and freed nothing. The ``rattle`` command turns it off
(:func:`hold`) until the command says its start-up is over (:func:`startup_done`)."""
import gc

_held = False  # hold() turned the collector off for the start-up


def hold():
    """Turn the collector off until :func:`startup_done`."""
    global _held
    gc.disable()
    _held = True


def startup_done():
    """The command's start-up is over: freeze what it made and turn the garbage collector
    back on, if :func:`hold` turned it off (a no-op otherwise)."""
    global _held
    if _held:
        gc.freeze()
        gc.enable()
        _held = False

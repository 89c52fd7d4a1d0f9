"""Integration templates: a stepper (dopri5.py, rk4.py) and the loop (loop.py).
:mod:`rattle.core.loops` joins a stepper and the loop into one module per method, compiled
once for every model; the model's rhs is passed in as a first-class function."""

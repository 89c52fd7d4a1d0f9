"""Integration templates: a stepper (dopri5.py, rk4.py) and the loop (loop.py). The code
generator copies them into each system module so numba compiles them with its rhs."""

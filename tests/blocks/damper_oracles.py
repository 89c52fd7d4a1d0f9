"""Closed forms shared by the tests of the multi-stage springs (clutch_damper,
arc_spring_damper)."""
import math


def stage_oracle(phi, ends, ks, k_stop):
    """Closed form on one side: sum_j<i k_j (a_j - a_j-1) + k_i (|phi| - a_i-1), and the
    stop beyond the last stage; returns (T_spring, stage number counted from 1)."""
    r = abs(phi)
    T, a_prev = 0.0, 0.0
    for i, (a, k) in enumerate(zip(ends, ks)):
        if r < a:
            return math.copysign(T + k * (r - a_prev), phi), i + 1
        T += k * (a - a_prev)
        a_prev = a
    return math.copysign(T + k_stop * (r - a_prev), phi), len(ends) + 1

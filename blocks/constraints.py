"""Kinematic constraints. The system graph merges the bodies they join into one degree of
freedom with reflected inertia; they have no kernel."""
from ..core.block import Constraint, Flange, Param, ParamError


class Rigid(Constraint):
    name = "rigid"
    summary = "Rigid coupling: the two flanges move together."
    equation = "theta_b = theta_a"
    ports = (Flange("a", "first body"), Flange("b", "second body"))

    @classmethod
    def ratio(cls, values):
        return 1.0


class GearRatio(Constraint):
    name = "gear_ratio"
    summary = "Ideal gear (no backlash, no compliance): omega_a = ratio * omega_b."
    equation = (
        "theta_b = theta_a / ratio\n"
        "torque on a = -(torque on b) / ratio   (lossless; follows from merging the bodies)"
    )
    ports = (Flange("a", "input (driving) body"), Flange("b", "output (driven) body"))
    params = (
        Param("ratio", "1", "speed ratio omega_a / omega_b (nonzero; negative reverses)"),
    )

    @classmethod
    def resolve(cls, values):
        if values["ratio"] == 0.0:
            raise ParamError("ratio", "must not be zero")
        return values

    @classmethod
    def ratio(cls, values):
        return 1.0 / values["ratio"]

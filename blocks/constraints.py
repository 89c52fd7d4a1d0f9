"""Kinematic constraints. The system graph merges the bodies they join into one degree of
freedom with reflected inertia; they have no kernel."""
from ..core.block import Constraint, Flange, Param, ParamError, TRANS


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
        Param("ratio", "1", "speed ratio omega_a / omega_b (nonzero; negative reverses)",
              typical=(-100.0, 100.0)),
    )

    @classmethod
    def resolve(cls, values):
        if values["ratio"] == 0.0:
            raise ParamError("ratio", "must not be zero")
        return values

    @classmethod
    def ratio(cls, values):
        return 1.0 / values["ratio"]


class Rolling(Constraint):
    name = "rolling"
    summary = ("Rolling without slip: a wheel (rotational) joined to a translational body, "
               "v = r omega.")
    equation = (
        "x_body = r theta_wheel,  v = r omega   (no slip, no compliance)\n"
        "force on the body = -(torque on the wheel) / r   (lossless; follows from merging)\n"
        "The merged degree of freedom is translational, its reference the body: inertia\n"
        "m + J / r^2 (kg); the wheel's J counts in the dynamics, not as weight (a vehicle\n"
        "block's axle loads use its own m)"
    )
    ports = (Flange("wheel", "wheel body (rotational)"),
             Flange("body", "translational body it carries (vehicle mass)", kind=TRANS))
    params = (Param("r", "m", "rolling radius", low=0.0, low_open=True, typical=(0.1, 1.5)),)

    @classmethod
    def ratio(cls, values):
        return values["r"]

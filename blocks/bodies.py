"""Bodies: the nodes of the system graph. They carry inertia and no law of their own."""
from ..core.block import Body, Output, Param, ROT, TRANS


class Inertia(Body):
    name = "inertia"
    summary = "Rotational rigid body (flywheel, gear, hub, wheel)."
    equation = "J * d(omega)/dt = sum of the torques of the blocks at its flange"
    kind = ROT
    inertia_param = "J"
    params = (Param("J", "kg*m^2", "moment of inertia about the axis", low=0.0,
                    typical=(1e-6, 1e4)),)


class Mass(Body):
    name = "mass"
    summary = "Translational rigid body (vehicle body)."
    equation = "m * dv/dt = sum of the forces of the blocks at its flange"
    kind = TRANS
    inertia_param = "m"
    params = (Param("m", "kg", "mass", low=0.0, typical=(1e-3, 1e5)),)


class Ground(Body):
    name = "ground"
    summary = "Fixed rotational body (housing): theta = 0, omega = 0; it takes any reaction."
    equation = "theta = 0"
    kind = ROT
    fixed = True
    params = ()

    @classmethod
    def inertia(cls, values):
        return 0.0

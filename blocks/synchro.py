"""Synchroniser (dog clutch) between a shaft-side hub and the gear that idles on that shaft.

Which gear a gearbox model drives is decided by which synchroniser is engaged, so one model
file serves every gear: give each synchroniser its ``gear_number`` and the model-wide
selection ``selected: $gear`` (``parameters: {gear: 2}``, ``--set gear=3``).

Engaged in ``rigid`` mode the block is a kinematic constraint: the graph merges gear and hub
into one degree of freedom and the kernel is not called (the block then has no outputs).
Engaged in ``spline`` mode it is a stiff torsional spring-damper (spline compliance). Open,
only the oil film between the gear bore and the shaft (or hub) couples them: a Petroff
(Couette) viscous drag.
"""

import numpy as np
from ..core.jit import jit

from .drag import journal_coefficient
from ..core.block import Block, Flange, Output, Param, ParamError, Signal

MODES = ("rigid", "spline")

_TRUE = ("true", "yes", "on", "1", "1.0", "engaged")
_FALSE = ("false", "no", "off", "0", "0.0", "open", "none")


@jit
def synchronizer_kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e):
    """Spline-engaged: T = k (theta_hub - theta_gear) + c_spline (omega_hub - omega_gear).
    Open: T = c (omega_hub - omega_gear), c = c_open + G eta (Petroff film).
    T is the torque of the hub on the gear: +T on the gear, -T on the hub."""
    hub = ports[0]
    gear = ports[1]
    spline = p[0]
    slip = omega[hub] - omega[gear]
    if spline > 0.5:
        twist = theta[hub] - theta[gear]
        k = p[1]
        c = p[2]
        T = k * twist + c * slip
        e[0] = 0.5 * k * twist * twist
        e[1] = c * slip * slip  # power T slip minus d/dt(1/2 k twist^2) = k twist slip
    else:
        c = p[3] + p[4] * u[0]
        T = c * slip
        e[0] = 0.0
        e[1] = c * slip * slip
    tau[hub] -= T
    tau[gear] += T
    y[0] = T
    y[1] = spline
    e[2] = 0.0


def petroff_coefficient(length, radius, gap, films=1.0):
    """Viscous coefficient per unit viscosity of ``films`` journal films (Petroff,
    docs/physics.md sec. 5): c / eta = n 2 pi L R^3 / j [m^3]. The seed's eq. 11 equals n = 2."""
    return films * journal_coefficient(length, radius, gap)


def _as_bool(raw):
    """Read the ``engaged`` override (YAML true/false, 1/0, yes/no arrive as text)."""
    text = str(raw).strip().lower()
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    raise ParamError("engaged", f"expected true or false (or 1, 0), got {raw!r}")


class Synchronizer(Block):
    name = "synchronizer"
    summary = ("Synchroniser / dog clutch between a shaft hub and an idling gear: rigid or "
               "spline-compliant when engaged, oil-film (Petroff) drag when open.")
    equation = (
        "engaged = (selected == gear_number), unless 'engaged' is given explicitly\n"
        "engaged, mode rigid:  omega_gear = omega_hub (bodies merged, no kernel, no outputs)\n"
        "engaged, mode spline: T = k_spline (theta_hub - theta_gear)\n"
        "                            + c_spline (omega_hub - omega_gear)\n"
        "open:                 T = c (omega_hub - omega_gear)  (oil-shear drag)\n"
        "    c = c_open, or from the film geometry (Petroff/Couette, docs/physics.md sec. 5):\n"
        "    c = films 2 pi eta L R^3 / j  (eta: signal input; the seed's eq. 11 = 2 films)\n"
        "torque +T on the gear, -T on the hub (T > 0: the hub drives the gear)\n"
        "stored 1/2 k_spline twist^2 (spline); dissipated c_spline slip^2 or c slip^2"
    )
    ports = (Flange("hub", "shaft side: synchroniser hub / sleeve on the shaft"),
             Flange("gear", "the gear idling on that shaft"))
    inputs = (
        Signal("eta", "Pa*s", "dynamic viscosity of the oil film (e.g. oil.eta); used only "
               "with the film geometry. Default 0.022 Pa s: 75W-90 near 80 degC "
               "(docs/sources.md section 6)", default=0.022),
    )
    params = (
        Param("gear_number", "1", "the gear this synchroniser engages (e.g. 2; any integer, "
              "e.g. -1 for reverse)", default=None, kind="int"),
        Param("selected", "1", "the selected gear, typically \"$gear\" from the model's "
              "parameters; engaged when selected == gear_number", default=None, kind="int"),
        Param("engaged", "1", "explicit state, true/false (or 1/0); overrides "
              "gear_number/selected when given", default=None, kind="text"),
        Param("mode", "1", "engaged behaviour: rigid constraint or spline spring-damper",
              default="rigid", kind="choice", choices=MODES),
        Param("k_spline", "N*m/rad", "torsional stiffness of the engaged splines/dogs "
              "(mode spline)", default=None, low=0.0, low_open=True, typical=(1e3, 1e9)),
        Param("c_spline", "N*m*s/rad", "viscous damping of the engaged splines (mode spline)",
              default=0.0, low=0.0, typical=(1e-4, 1e4)),
        Param("c_open", "N*m*s/rad", "viscous drag coefficient when open (or give the film "
              "geometry); neither: no drag", default=None, low=0.0, typical=(1e-6, 10.0)),
        Param("film_length", "m", "axial length L of the bore film (Petroff drag when open)",
              default=None, low=0.0, low_open=True, typical=(1e-3, 0.2)),
        Param("film_radius", "m", "radius R of the bore film (the bore, not the pitch radius)",
              default=None, low=0.0, low_open=True, typical=(1e-3, 0.3)),
        Param("film_gap", "m", "radial clearance j of the bore film", default=None, low=0.0,
              low_open=True, typical=(1e-6, 2e-3)),
        Param("films", "1", "number of such films in parallel (the seed's eq. 11 is 2)",
              default=1.0, low=0.0, low_open=True, typical=(1.0, 10.0)),
    )
    outputs = (
        Output("torque", "N*m", "torque T of the hub on the gear (transmitted when spline-"
               "engaged, drag when open)"),
        Output("engaged", "1", "1 when engaged, 0 when open"),
    )
    kernel = synchronizer_kernel
    #: the model refuses a ``selected`` that no synchroniser's ``gear_number`` matches (0:
    #: none engaged, neutral): ``--set gear=7`` on a five-speed box would run in neutral
    selects = ("selected", "gear_number")

    @classmethod
    def resolve(cls, values):
        num, sel, eng = values.get("gear_number"), values.get("selected"), values.get("engaged")
        if eng is not None:  # an explicit value overrides the gear selection
            engaged = _as_bool(eng)
        elif num is not None and sel is not None:
            engaged = int(num) == int(sel)
        elif num is None and sel is None:
            raise ParamError("engaged", "say when it is engaged: give gear_number and "
                             "selected (e.g. selected: \"$gear\"), or engaged: true/false")
        else:
            missing = "selected" if sel is None else "gear_number"
            raise ParamError(missing, "gear_number and selected go together")
        if engaged and values["mode"] == "spline" and values.get("k_spline") is None:
            raise ParamError("k_spline", "mode spline needs k_spline")
        geometry = [values.get(n) for n in ("film_length", "film_radius", "film_gap")]
        given = [g is not None for g in geometry]
        if any(given):
            if not all(given):
                absent = [n for n, g in zip(("film_length", "film_radius", "film_gap"), given)
                          if not g][0]
                raise ParamError(absent, "the film geometry needs film_length, film_radius "
                                 "and film_gap")
            if values.get("c_open") is not None:
                raise ParamError("c_open", "give either c_open or the film geometry, not both")
            shape = petroff_coefficient(*geometry, values["films"])
        else:
            shape = 0.0
        return dict(values, _engaged=engaged, _shape=shape)

    @classmethod
    def pack(cls, values):
        spline = 1.0 if values["_engaged"] and values["mode"] == "spline" else 0.0
        k = values.get("k_spline") or 0.0
        c_open = values.get("c_open") or 0.0
        return np.array([spline, k, values["c_spline"], c_open, values["_shape"]],
                        dtype=np.float64)

    @classmethod
    def constraint_ratio(cls, values):
        if values["_engaged"] and values["mode"] == "rigid":
            return 1.0
        return None

    @classmethod
    def speed_ratio(cls, values):
        # only an engaged synchroniser ties the speeds; an open one lets the gear idle at
        # the speed its mesh gives it
        return 1.0 if values["_engaged"] else None

"""Typed base classes of every block, built-in or plugin.

A block type states only its own law, like a Modelica component: its ports, parameters,
internal states, outputs and a numba-compiled kernel (decorated with
:data:`rattle.core.jit.jit`). The system assembler (:mod:`rattle.core.codegen`) calls every
kernel with views into the system's arrays at constant offsets.

Kernel signature (all arrays float64 except ``ports``)::

    kernel(t, theta, omega, ports, p, x, dx, u, y, tau, e)

``theta``, ``omega``
    position and velocity of every body of the system (rad and rad/s, or m and m/s);
``ports``
    int64 indices of the bodies at this block's flanges, in the order of ``ports``;
``p``
    this block's packed parameters (:meth:`Block.pack`), SI;
``x``, ``dx``
    this block's internal states and the kernel's derivatives of them;
``u``
    this block's signal inputs, in the order of ``inputs``;
``y``
    this block's outputs, in the order of ``outputs`` (the kernel writes every entry);
``tau``
    generalised force on every body (N m or N); the kernel *adds* its reaction on each port
    body, equal and opposite where the law is an interaction;
``e``
    three entries the kernel writes: stored energy (J), dissipated power (W, >= 0 for a
    passive element) and power supplied to the system (W, sources only). They feed the
    energy ledger that the solver integrates.

A block whose torque is a sum of orders of its body's angle (an engine, a test-bench
excitation) declares them for ``rattle response`` by three classmethods:
:meth:`Block.excitation_orders`, :meth:`Block.order_amplitudes` and
:meth:`Block.orders_off` (see ``blocks/sources.py``, ``harmonic_torque``).

Blocks with a clearance (backlash) also give ``clearance_kernel(theta, omega, ports, p)``
returning ``(X, Xdot, half_gap)``: the relative displacement, its rate and half the
clearance. The solver locates the entry into contact (|X| = half_gap) from its dense output.

The views check no bounds. A kernel writes only ``y``, ``dx``, ``e`` and ``tau`` at its port
bodies, and reads only its own entries (``theta``, ``omega`` and ``tau`` of its port bodies,
all of the others); a clearance kernel writes nothing. A plugin kernel is checked for this
once, when it first runs (:mod:`rattle.core.kernelcheck`).
"""
from dataclasses import dataclass, field
import math

import numpy as np

ROT = "rotational"
TRANS = "translational"

REQUIRED = object()  # sentinel: the parameter has no default


@dataclass(frozen=True)
class Flange:
    """A physical port: the block applies a torque (ROT) or a force (TRANS) to a body."""

    name: str
    doc: str
    kind: str = ROT


@dataclass(frozen=True)
class Signal:
    """A causal signal input, wired from another block's output (``BLOCK.OUTPUT``) or set
    to a constant in the model file. ``default=None`` makes wiring it mandatory."""

    name: str
    unit: str
    doc: str
    default: float = None


@dataclass(frozen=True)
class Output:
    """A recorded output; it can also be wired into another block's signal input."""

    name: str
    unit: str
    doc: str


@dataclass(frozen=True)
class State:
    """An internal state. ``scale`` is its nominal magnitude (SI) for error control."""

    name: str
    unit: str
    doc: str
    scale: float = 1.0
    initial: float = 0.0


@dataclass(frozen=True)
class Param:
    """A parameter: SI unit, default, bounds and a one-line description.

    ``kind`` is ``"scalar"`` (a number), ``"choice"`` (one of ``choices``, packed as its
    index), ``"list"`` (a sequence of numbers in ``unit``) or ``"table"`` (a mapping or
    two-column list; the block's :meth:`Block.resolve` interprets it), ``"int"`` (an
    integer, structural: it may change the number of states), or ``"text"`` (a string).
    ``default=None`` makes a parameter optional; ``REQUIRED`` makes it mandatory.

    ``typical=(lo, hi)`` (SI) is the range where real drivelines live, generous, inside
    the hard bounds: a value given outside it (0 excepted) is a warning, an error under
    ``--strict`` (:mod:`rattle.core.plausible`); for a list, each entry. None: not checked.
    """

    name: str
    unit: str
    doc: str
    default: object = REQUIRED
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    kind: str = "scalar"
    choices: tuple = ()
    typical: tuple = None

    def bounds_text(self):
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        lo = "(" if self.low_open else "["
        hi = ")" if self.high_open else "]"
        if self.low == -math.inf and self.high == math.inf:
            return "any"
        return f"{lo}{_fmt(self.low)}, {_fmt(self.high)}{hi}"

    def typical_text(self):
        """``"; typical 0.001..0.5"`` for the documentation, or '' without a range."""
        if self.typical is None:
            return ""
        from .plausible import num

        return f"; typical {num(self.typical[0])}..{num(self.typical[1])}"

    def check_bounds(self, value):
        """Return an error text if ``value`` is outside the bounds, else None."""
        if self.low_open and not value > self.low:
            return f"must be > {_fmt(self.low)} {self.unit_text()}"
        if not self.low_open and not value >= self.low:
            return f"must be >= {_fmt(self.low)} {self.unit_text()}"
        if self.high_open and not value < self.high:
            return f"must be < {_fmt(self.high)} {self.unit_text()}"
        if not self.high_open and not value <= self.high:
            return f"must be <= {_fmt(self.high)} {self.unit_text()}"
        return None

    def unit_text(self):
        return "" if self.unit in ("", "1") else self.unit


def _fmt(v):
    if v == math.inf:
        return "inf"
    if v == -math.inf:
        return "-inf"
    return f"{v:g}"


class ParamError(ValueError):
    """Raised by :meth:`Block.resolve` for a bad value; ``field`` names the parameter,
    ``also`` the others that the condition involves (the error is blamed on the ``--set``
    of any of them)."""

    def __init__(self, field, message, also=()):
        self.field = field
        self.also = tuple(also)
        super().__init__(message)


class Block:
    """Base of every block type. Subclasses set the class attributes below."""

    #: registry name, as written in ``type:`` of a model file
    name = None
    #: one-line summary
    summary = ""
    #: the law the kernel implements (text; shown by ``rattle blocks NAME``)
    equation = ""
    ports: tuple = ()
    inputs: tuple = ()
    outputs: tuple = ()
    params: tuple = ()
    states: tuple = ()
    kernel = None
    clearance_kernel = None

    @classmethod
    def kernels_for(cls, values):
        """The (kernel, clearance_kernel) that compute a block of this type with these
        parameter values (SI, by name): the class's own by default. A type whose option
        costs time even when it is off gives a leaner pair without it (gear_mesh without
        its tooth-passing variation): blocks with another pair form groups of their own."""
        return cls.kernel, cls.clearance_kernel
    #: outputs depend directly on inputs (for algebraic-loop detection)
    feedthrough = True
    #: if True, the layout appends to the packed parameters the inertia (kg m^2 or kg) of
    #: the degree of freedom at each port, reflected to the port's body (0 for a fixed one)
    port_inertia = False
    #: if True, the block is evaluated after every other block (core/ixtable.py), so that
    #: ``tau`` at its port bodies holds the sum of every other block's torque there when
    #: its kernel reads it: for a law that depends on its body's acceleration (an inertial
    #: coupling such as pendulum_absorber, which solves its body's equation of motion). Each
    #: port body must be the only body of its DOF and have one such block (core/system.py
    #: checks it)
    reads_port_torque = False
    #: if True, the block is a clutch whose stick torque the system solves jointly with
    #: every other such block's after all kernels (core/stick.py): its kernel writes the
    #: outputs that solve reads (core.stick.Y_*) and applies no torque itself
    stick_constraint = False
    #: if True, the layout appends (after any port inertias) the mass (kg) of the
    #: translational bodies in the degree of freedom of each port, reflected to the port's
    #: body: what weighs, without the J / r^2 of rotating bodies merged into that DOF
    port_mass = False
    #: unit of a clearance block's coordinate X (``clearance_kernel``): m along a line of
    #: action (gear_mesh), rad for an angular gap (backlash); its impact velocity is per s
    clearance_unit = "m"
    #: a plugin class that takes over an existing block type sets this to its name
    #: (``replaces = "inertia"``); without it, a second class of the same name is an error.
    #: It must be the class's own ``name``, an installed type, and a body for a body of the
    #: same kind, a block that is not a body for one that is not (core/registry.py)
    replaces = None
    #: table parameters that may name a measured file (``{file: trace.csv, y: torque}``,
    #: :mod:`rattle.core.tablefile`): :meth:`resolve` then gets a ``MeasuredTable``, which
    #: ``parse_table`` (blocks/sources.py) reads like inline rows
    measured_tables = ()

    # --- hooks a block may override -------------------------------------------------
    @classmethod
    def resolve(cls, values):
        """Check and complete the parameter values (SI); return the dict to pack.

        Raise :class:`ParamError` for inconsistent values. The default returns them as given.
        """
        return values

    @classmethod
    def pack(cls, values):
        """Pack resolved values into the float array the kernel reads (declared order)."""
        out = []
        for prm in cls.params:
            v = values.get(prm.name)
            if prm.kind == "choice":
                out.append(float(prm.choices.index(v)))
            elif prm.kind in ("scalar", "int"):
                out.append(math.nan if v is None else float(v))
            elif prm.kind == "list":
                out.extend(float(a) for a in (v or ()))
            # tables and text are packed by the block's own pack()
        return np.asarray(out, dtype=np.float64)

    @classmethod
    def internal_states(cls, values):
        """The internal states for these parameter values (default: ``states``)."""
        return list(cls.states)

    @classmethod
    def speed_ratio(cls, values):
        """omega_b / omega_a in steady motion (for consistent initial speeds), or None."""
        return None

    @classmethod
    def initial_states(cls, values, theta, omega):
        """Default initial values of the internal states, from the port bodies' initial
        positions and speeds (port order), or None for the states' own ``initial``.
        Values given in the model file take precedence."""
        return None

    @classmethod
    def constraint_ratio(cls, values):
        """For these values, does the block act as a rigid constraint omega_b = r omega_a?

        Return r to have the graph merge its two bodies (the kernel is then not called, e.g.
        an engaged synchroniser in rigid mode), or None (the default) for a kernel block.
        """
        return None

    @classmethod
    def contact_duration(cls, values, inertia_a, inertia_b):
        """Duration of one contact (s), for the step cap of clearance blocks, or None."""
        return None

    @classmethod
    def position_scale(cls, values):
        """Nominal position error scale (rad or m) for each port body, or None."""
        return None

    # --- an order excitation (rattle response; docs/physics.md section 14) -----------
    @classmethod
    def excitation_orders(cls, values):
        """The orders (per revolution of the body at the block's first port) of a torque
        the block applies as a function of that body's angle, or None (the default): the
        block is no order excitation. A block that returns orders also gives their
        amplitudes (:meth:`order_amplitudes`) and the overrides that silence them
        (:meth:`orders_off`); ``rattle response`` then takes it as an excitation."""
        return None

    @classmethod
    def order_amplitudes(cls, values, omega, inputs):
        """Complex amplitudes U_k (N m), one per order of :meth:`excitation_orders`: the
        pulsating torque on the first port's body, turning steadily at ``omega`` (rad/s)
        with the signal inputs at ``inputs`` (their values at the operating point, in the
        order of ``inputs``), is T_p(theta) = sum_k Re(U_k exp(i o_k theta)) =
        sum_k |U_k| cos(o_k theta + arg U_k). Raise :class:`ParamError` (field, why) where
        the values give no order law."""
        raise NotImplementedError(f"{cls.name} declares orders but no order_amplitudes")

    @classmethod
    def orders_off(cls, values):
        """Overrides {parameter: value as model text} that set the orders' amplitudes to
        zero and keep the rest (the mean torque): the linearised model of ``rattle modes``,
        ``campbell`` and ``response`` takes them, so that its Jacobian does not see the
        angle derivative of the excitation at the operating angle as a stiffness."""
        return {}

    @classmethod
    def describe(cls):
        """Documentation text for ``rattle blocks NAME``."""
        from ..core.units import unit_label

        lines = [f"{cls.name}: {cls.summary}", ""]
        if cls.equation:
            lines += ["Equation:", *("    " + l for l in cls.equation.strip().splitlines()), ""]
        if cls.ports:
            lines.append("Ports (flanges):")
            for f in cls.ports:
                lines.append(f"    {f.name:<14} {f.kind:<14} {f.doc}")
            lines.append("")
        if cls.inputs:
            lines.append("Signal inputs:")
            for s in cls.inputs:
                d = "required" if s.default is None else f"default {s.default}"
                lines.append(f"    {s.name:<14} [{unit_label(s.unit)}] {d}. {s.doc}")
            lines.append("")
        if cls.params:
            lines.append("Parameters:")
            for p in cls.params:
                if p.default is REQUIRED:
                    d = "required"
                elif p.default is None:
                    d = "optional"
                else:
                    d = f"default {p.default}"
                lines.append(
                    f"    {p.name:<14} [{unit_label(p.unit)}] {d}; {p.bounds_text()}"
                    f"{p.typical_text()}. {p.doc}"
                )
            lines.append("")
        if cls.states:
            lines.append("Internal states:")
            for s in cls.states:
                lines.append(f"    {s.name:<14} [{unit_label(s.unit)}] {s.doc}")
            lines.append("")
        if cls.outputs:
            lines.append("Outputs:")
            for o in cls.outputs:
                lines.append(f"    {o.name:<14} [{unit_label(o.unit)}] {o.doc}")
            lines.append("")
        return "\n".join(lines).rstrip() + "\n"


class Body(Block):
    """A body: a node of the system graph with its own position and velocity."""

    kind = ROT
    #: name of the inertia (or mass) parameter
    inertia_param = "J"
    #: a fixed body (ground) has no degree of freedom
    fixed = False

    @classmethod
    def inertia(cls, values):
        return float(values[cls.inertia_param])


class Constraint(Block):
    """A kinematic constraint omega_b = ratio * omega_a; the graph merges its bodies."""

    @classmethod
    def ratio(cls, values):
        raise NotImplementedError

    @classmethod
    def speed_ratio(cls, values):
        return cls.ratio(values)

    @classmethod
    def constraint_ratio(cls, values):
        return cls.ratio(values)

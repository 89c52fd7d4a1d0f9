"""From the system graph to arrays: the state, parameter and work layouts of one model.

State vector ``s``: positions q of the free DOFs, their velocities, the blocks' internal
states, then two ledger states (work supplied by sources, energy dissipated; J).

Parameter vector ``p``: per body its ratio theta_body / q_dof (0 for fixed bodies), per DOF
1/M and M, then each kernel block's packed parameters. Parameter values live only here, so
a new value never recompiles; the code generator sees offsets and lengths only.

Work vector ``W``: body theta, omega and tau, block outputs Y, block inputs U, block energy
entries E (3 per block), four system values (kinetic energy, stored energy, work in,
dissipated energy), and a flag: 1 + the number of a kernel that raised an exception.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from .block import ROT
from .errors import ModelError
from .ixtable import build_table, canonical_order, clearance_groups, kernel_groups
from .stick import scratch_size


@dataclass
class KernelBlock:
    name: str
    spec: object
    ports: list  # body indices
    p_off: int
    p_len: int
    x_off: int
    x_len: int
    u_off: int
    u_len: int
    y_off: int
    y_len: int
    e_off: int
    wires: list  # (u index, Y index) pairs
    states: list  # State objects
    constants: list = field(default_factory=list)  # (u index, value) of constant inputs


@dataclass
class Signal:
    name: str
    unit: str
    description: str
    w_index: int


@dataclass
class Layout:
    graph: object
    bodies: list  # body names
    body_index: dict
    body_kind: dict
    body_ratio: list  # theta_body / q
    body_dof: list  # dof index or -1
    ndof: int
    dofs: list
    kernels: list
    clearances: list  # indices into kernels
    n_states: int
    state_names: list
    state_units: list
    p: np.ndarray
    nW: int
    w_theta: int
    w_omega: int
    w_tau: int
    w_Y: int
    nY: int
    w_U: int
    nU: int
    w_E: int
    nE: int
    w_sys: int
    ledger: int  # index of the first ledger state
    p_ratio: int
    p_invm: int
    p_mass: int
    signals: dict = field(default_factory=dict)  # name -> Signal
    groups: list = field(default_factory=list)  # (kernel, [kernel index]) per call site
    cgroups: list = field(default_factory=list)  # (clearance kernel, [kernel index])
    calls: list = field(default_factory=list)  # how each group is called (callsites.py)
    movable: list = field(default_factory=list)  # indices of the bodies a switch can move
    ix: np.ndarray = None  # the index table the generated system reads (ixtable.py)
    sticks: list = field(default_factory=list)  # kernel indices of stick_constraint blocks
    w_stick: int = 0  # W index of the stick solve's scratch
    #: seconds that checking its new plugin kernels took (kernelcheck.py; their compile)
    check_time: float = 0.0

    @property
    def model(self):
        return self.graph.model


SYSTEM_SIGNALS = (
    ("system.kinetic_energy", "J", "kinetic energy of all bodies, sum 1/2 M qdot^2"),
    ("system.stored_energy", "J", "energy stored in the blocks (springs, meshes)"),
    ("system.work_in", "J", "work supplied by the sources since the start"),
    ("system.dissipated", "J", "energy dissipated by the blocks since the start"),
)


def build_layout(sg):
    model = sg.model
    bodies = list(model.bodies())
    body_index = {b: i for i, b in enumerate(bodies)}
    body_kind = {b: model.blocks[b].cls.kind for b in bodies}
    ndof = len(sg.free_dofs)
    body_ratio = [0.0] * len(bodies)
    body_dof = [-1] * len(bodies)
    for d in sg.dofs:
        for b in d.bodies:
            if d.index >= 0:
                body_ratio[body_index[b]] = d.ratios[b]
                body_dof[body_index[b]] = d.index
    nb = len(bodies)
    p_ratio, p_invm, p_mass = 0, nb, nb + ndof
    p_parts = [np.array(body_ratio, dtype=float)]
    p_parts.append(np.array([1.0 / d.inertia for d in sg.free_dofs], dtype=float))
    p_parts.append(np.array([d.inertia for d in sg.free_dofs], dtype=float))
    p_off = nb + 2 * ndof
    x_off = 2 * ndof
    state_names = []
    state_units = []
    for d in sg.free_dofs:
        state_names.append(f"{d.name}.theta" if d.kind == ROT else f"{d.name}.x")
        state_units.append("rad" if d.kind == ROT else "m")
    for d in sg.free_dofs:
        state_names.append(f"{d.name}.omega" if d.kind == ROT else f"{d.name}.v")
        state_units.append("rad/s" if d.kind == ROT else "m/s")
    kernels = []
    u_off = y_off = e_off = 0
    y_index = {}  # (block, output) -> Y index
    order, level = canonical_order(model, sg.order)
    for name in order:
        spec = model.blocks[name]
        cls = spec.cls
        packed = np.asarray(cls.pack(spec.values), dtype=np.float64).ravel()
        if cls.port_inertia:
            extra = []
            for p in cls.ports:
                d = sg.body_dof[spec.connect[p.name]]
                r = d.ratios[spec.connect[p.name]]
                extra.append(d.inertia / r**2 if d.index >= 0 else 0.0)
            packed = np.concatenate([packed, extra])
        if cls.port_mass:
            packed = np.concatenate([packed, [_translational_mass(sg, spec.connect[p.name])
                                              for p in cls.ports]])
        states = cls.internal_states(spec.values)
        kb = KernelBlock(
            name=name, spec=spec, ports=[body_index[spec.connect[p.name]] for p in cls.ports],
            p_off=p_off, p_len=packed.size, x_off=x_off, x_len=len(states), u_off=u_off,
            u_len=len(cls.inputs), y_off=y_off, y_len=len(cls.outputs), e_off=e_off, wires=[],
            states=states)
        p_parts.append(packed)
        p_off += packed.size
        x_off += len(states)
        for st in states:
            state_names.append(f"{name}.{st.name}")
            state_units.append(st.unit)
        for j, out in enumerate(cls.outputs):
            y_index[(name, out.name)] = y_off + j
        u_off += len(cls.inputs)
        y_off += len(cls.outputs)
        e_off += 3
        kernels.append(kb)
    for kb in kernels:
        for j, sig in enumerate(kb.spec.cls.inputs):
            if sig.name in kb.spec.constants:
                kb.constants.append((kb.u_off + j, kb.spec.constants[sig.name]))
                continue
            blk, out, _ = kb.spec.inputs[sig.name]
            kb.wires.append((kb.u_off + j, y_index[(blk, out)]))
    _check_port_torque_readers(sg, kernels)
    _check_sticks(sg, kernels)
    ledger = x_off
    state_names += ["system.work_in", "system.dissipated"]
    state_units += ["J", "J"]
    n_states = ledger + 2
    w_theta, w_omega, w_tau = 0, nb, 2 * nb
    w_Y = 3 * nb
    w_U = w_Y + y_off
    w_E = w_U + u_off
    w_sys = w_E + e_off
    sticks = [i for i, kb in enumerate(kernels) if kb.spec.cls.stick_constraint]
    w_stick = w_sys + 4  # the stick solve's scratch (core/stick.py), if there are sticks
    n_scratch = scratch_size(ndof, len(sticks)) if sticks else 0
    nW = w_sys + 5 + n_scratch  # the last slot: the number of a kernel that raised (codegen)
    groups = kernel_groups(kernels, level)
    cgroups = clearance_groups(kernels, groups)
    clearances = [i for _, members in cgroups for i in members]
    lay = Layout(graph=sg, bodies=bodies, body_index=body_index, body_kind=body_kind,
                 body_ratio=body_ratio, body_dof=body_dof, ndof=ndof, dofs=sg.free_dofs,
                 kernels=kernels, clearances=clearances, n_states=n_states,
                 state_names=state_names, state_units=state_units,
                 p=np.concatenate(p_parts) if p_parts else np.zeros(0), nW=nW,
                 w_theta=w_theta, w_omega=w_omega, w_tau=w_tau, w_Y=w_Y, nY=y_off, w_U=w_U,
                 nU=u_off, w_E=w_E, nE=e_off, w_sys=w_sys, ledger=ledger, p_ratio=p_ratio,
                 p_invm=p_invm, p_mass=p_mass, groups=groups, cgroups=cgroups,
                 movable=sorted(body_index[b] for b in sg.movable), sticks=sticks,
                 w_stick=w_stick)
    lay.ix = build_table(lay)
    for kb in kernels:
        for j, out in enumerate(kb.spec.cls.outputs):
            lay.signals[f"{kb.name}.{out.name}"] = Signal(
                f"{kb.name}.{out.name}", out.unit, out.doc, w_Y + kb.y_off + j)
    for b in bodies:
        rot = body_kind[b] == ROT
        lay.signals[f"{b}.theta" if rot else f"{b}.x"] = Signal(
            f"{b}.theta" if rot else f"{b}.x", "rad" if rot else "m",
            f"{'angle' if rot else 'position'} of body {b}", w_theta + body_index[b])
        lay.signals[f"{b}.omega" if rot else f"{b}.v"] = Signal(
            f"{b}.omega" if rot else f"{b}.v", "rad/s" if rot else "m/s",
            f"{'angular velocity' if rot else 'velocity'} of body {b}", w_omega + body_index[b])
    for j, (name, unit, doc) in enumerate(SYSTEM_SIGNALS):
        lay.signals[name] = Signal(name, unit, doc, w_sys + j)
    return lay


def _check_sticks(sg, kernels):
    """The outputs of an ideal clutch (``stick_constraint``) are complete only after the
    stick solve, which follows every kernel: no block may read them."""
    sticks = {kb.name for kb in kernels if kb.spec.cls.stick_constraint}
    for kb in kernels:
        for sig, (blk, out, _) in kb.spec.inputs.items():
            if blk in sticks:
                raise ModelError(
                    f"block {kb.name!r} reads {blk}.{out}: the outputs of an "
                    f"{sg.model.blocks[blk].cls.name} are complete only after every block "
                    f"(its stick solve) and cannot be wired", sg.model.file, kb.spec.line,
                    f"blocks.{kb.name}.inputs.{sig}")


def _check_port_torque_readers(sg, kernels):
    """A block that reads the torque at its ports (``reads_port_torque``: it solves its
    body's equation of motion) sees only what the other blocks put on that body: each port
    body must be alone in its DOF, movable by no switch, with no second such block on it,
    and no block may read its outputs (it is evaluated after all of them)."""
    model = sg.model
    readers = [kb for kb in kernels if kb.spec.cls.reads_port_torque]
    if not readers:
        return
    held = {kb.spec.connect[p.name]: kb.name for kb in kernels if kb.spec.cls.stick_constraint
            for p in kb.spec.cls.ports}
    names = {kb.name for kb in readers}
    taken = {}
    for kb in kernels:
        for sig, (blk, out, _) in kb.spec.inputs.items():
            if blk in names:
                raise ModelError(
                    f"block {kb.name!r} reads {blk}.{out}: the outputs of a "
                    f"{model.blocks[blk].cls.name} cannot be wired (it is evaluated after every "
                    f"other block)", model.file, kb.spec.line, f"blocks.{kb.name}.inputs.{sig}")
    for kb in readers:
        for port in kb.spec.cls.ports:
            body = kb.spec.connect[port.name]
            d = sg.body_dof[body]
            why = None
            if d.index < 0:
                why = "is fixed"
            elif len(d.bodies) > 1:
                why = (f"shares its degree of freedom with {', '.join(b for b in d.bodies if b != body)}"
                       f" (joined rigidly): join them by a spring, or put the block on a body "
                       f"of its own DOF")
            elif body in held:
                why = (f"is held by the ideal clutch {held[body]!r}, whose stick torque "
                       f"depends on the body's acceleration too")
            elif body in taken:
                why = f"carries {taken[body]!r} already (one such block per body)"
            if why:
                raise ModelError(f"{kb.spec.cls.name} {kb.name!r} solves the equation of motion "
                                 f"of its {port.name} {body!r}, which {why}", model.file,
                                 kb.spec.line, f"blocks.{kb.name}.connect.{port.name}")
            taken[body] = kb.name


def initial_work(lay):
    """The work vector with the constant signal inputs in place (rhs never writes them)."""
    W = np.zeros(lay.nW)
    for kb in lay.kernels:
        for ui, value in kb.constants:
            W[lay.w_U + ui] = value
    return W


def _translational_mass(sg, body):
    """Mass (kg) of the translational bodies in ``body``'s DOF, reflected to ``body``."""
    from .block import TRANS

    d = sg.body_dof[body]
    if d.index < 0:
        return 0.0
    blocks = sg.model.blocks
    total = sum(blocks[b].cls.inertia(blocks[b].values) * d.ratios[b] ** 2
                for b in d.bodies if blocks[b].cls.kind == TRANS)
    return total / d.ratios[body] ** 2


def initial_state(lay):
    """Initial state vector from the model's ``initial`` section and the blocks' defaults."""
    model = lay.model
    sg = lay.graph
    y = np.zeros(lay.n_states)
    steady = model.initial.get("steady")
    explicit = {b: dict(v) for b, v in model.initial.items() if b != "steady"}
    if steady and "omega" in explicit.get(steady[0], {}):
        # the speed of the steady motion's own body sets the whole kinematic group: the
        # override of initial.BODY.omega moves the steady motion, not that body alone
        steady = (steady[0], explicit[steady[0]].pop("omega"))
    spread = _spread_speed(sg, *steady) if steady else {}
    for d in lay.dofs:
        for which, off in (("theta", 0), ("omega", lay.ndof)):
            given = [(b, explicit[b][which] / d.ratios[b]) for b in d.bodies
                     if which in explicit.get(b, {})]
            for b, q in given[1:]:
                if not math.isclose(q, given[0][1], rel_tol=1e-9, abs_tol=1e-12):
                    raise ModelError(
                        f"initial {which} of {b!r} disagrees with that of {given[0][0]!r}: "
                        f"they are joined rigidly (one degree of freedom)", model.file, None,
                        f"initial.{b}.{which}")
            if given:
                y[off + d.index] = given[0][1]
            elif which == "omega":
                from_spread = [spread[b] / d.ratios[b] for b in d.bodies if b in spread]
                if from_spread:
                    y[off + d.index] = from_spread[0]
    for kb in lay.kernels:
        th = [_body_value(lay, y, b, 0) for b in kb.ports]
        om = [_body_value(lay, y, b, lay.ndof) for b in kb.ports]
        auto = kb.spec.cls.initial_states(kb.spec.values, th, om)
        for j, st in enumerate(kb.states):
            default = st.initial if auto is None else auto[j]
            y[kb.x_off + j] = kb.spec.initial.get(st.name, default)
    return y


def _body_value(lay, y, body, offset):
    d = lay.body_dof[body]
    return lay.body_ratio[body] * y[offset + d] if d >= 0 else 0.0


def _spread_speed(sg, body, omega0):
    """Speeds of all bodies in steady motion, from one body's speed through the couplings."""
    model = sg.model
    speeds = {body: omega0}
    stack = [body]
    while stack:
        a = stack.pop()
        for blk in sg.neighbors(a):
            spec = model.blocks[blk]
            if len(spec.cls.ports) != 2:
                continue
            r = spec.cls.speed_ratio(spec.values)
            if r is None:
                continue
            pa, pb = spec.cls.ports[0].name, spec.cls.ports[1].name
            ba, bb = spec.connect[pa], spec.connect[pb]
            if ba == a and bb not in speeds:
                speeds[bb] = speeds[a] * r
                stack.append(bb)
            elif bb == a and ba not in speeds:
                speeds[ba] = speeds[a] / r
                stack.append(ba)
    fixed = {b for d in sg.dofs if d.index < 0 for b in d.bodies}
    relations = [(spec, rel) for spec in model.blocks.values()
                 if (rel := _speed_relation(spec)) is not None]
    if relations:
        speeds = _solve_relations(sg, speeds, relations, fixed)
    return {b: v for b, v in speeds.items() if b not in fixed}


def _speed_relation(spec):
    rel = getattr(spec.cls, "speed_relation", None)
    return rel(spec.values) if rel is not None else None


def _solve_relations(sg, speeds, relations, fixed):
    """The speeds of steady motion where a block of three or more ports relates its bodies'
    speeds linearly (``speed_relation``: coefficients c with sum_i c_i omega_i = 0, a planet
    mesh's rolling): every such relation, every 2-port speed ratio between free bodies and
    every merged DOF's ratios as one linear system in the unknown speeds, the known ones
    (the spread and the fixed bodies, at rest) on the right; a body is set where the system
    determines it. A 2-port block to a fixed body (a drag's spring-damper to the housing)
    is no relation: it does not hold its body in steady motion."""
    model = sg.model
    known = {**speeds, **{b: 0.0 for b in fixed}}
    rows = []
    for spec, coeffs in relations:
        rows.append({spec.connect[p.name]: c for p, c in zip(spec.cls.ports, coeffs)})
    bodies = model.bodies()
    for spec in model.blocks.values():
        if len(spec.cls.ports) == 2 and spec.name not in bodies:
            r = spec.cls.speed_ratio(spec.values)
            a, b = (spec.connect[p.name] for p in spec.cls.ports)
            # a coupling to the housing (a drag's spring-damper) does not hold its body
            if r is not None and a != b and a not in fixed and b not in fixed:
                rows.append({b: 1.0, a: -r})
    for d in sg.dofs:
        for b in d.bodies[1:]:
            rows.append({b: d.ratios[d.bodies[0]], d.bodies[0]: -d.ratios[b]})
    unknown = sorted({b for row in rows for b in row if b not in known})
    if not unknown:
        return speeds
    col = {b: j for j, b in enumerate(unknown)}
    A = np.zeros((len(rows), len(unknown)))
    rhs = np.zeros(len(rows))
    for i, row in enumerate(rows):
        for b, c in row.items():
            if b in col:
                A[i, col[b]] += c
            else:
                rhs[i] -= c * known[b]
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    _, sv, vt = np.linalg.svd(A)
    rank = int(np.sum(sv > 1e-12 * max(sv.max(initial=0.0), 1.0)))
    null = vt[rank:]
    out = dict(speeds)
    for b, j in col.items():
        if null.size == 0 or np.max(np.abs(null[:, j])) < 1e-9:
            out[b] = float(sol[j])
    return out


def tolerances(lay, solver):
    """Per-state absolute scales and relative weights of the error test (see loop.py).

    Positions: absolute, ``rtol`` times a nominal scale (a fraction of the backlash angle of
    an attached pair, else ``angle_scale`` / ``length_scale``), never relative to |theta|:
    absolute angles grow without bound, what matters is the twist and the mesh
    displacement. Speeds and internal states: ``rtol (scale + max(|y|, |y_new|))`` with
    ``speed_error: relative`` (the default), ``rtol scale`` with ``absolute``. The two
    ledger states are outside the norm (``atol = inf``) unless ``ledger_error: in_norm``.
    """
    rtol = solver["rtol"]
    n = lay.n_states
    atol = np.zeros(n)
    rel = np.zeros(n)
    relative = 1.0 if solver.get("speed_error", "relative") == "relative" else 0.0
    pos_scale = {}
    for kb in lay.kernels:
        sc = kb.spec.cls.position_scale(kb.spec.values)
        if sc is None:
            continue
        for bi, s in zip(kb.ports, sc):
            b = lay.bodies[bi]
            pos_scale[b] = min(pos_scale.get(b, math.inf), s)
    for d in lay.dofs:
        default = solver["angle_scale"] if d.kind == ROT else solver["length_scale"]
        scale = default
        for b in d.bodies:
            if b in pos_scale:
                scale = min(scale, pos_scale[b] / abs(d.ratios[b]))
        atol[d.index] = rtol * scale
        atol[lay.ndof + d.index] = rtol * solver["speed_scale"]
        rel[lay.ndof + d.index] = relative
    for kb in lay.kernels:
        for j, st in enumerate(kb.states):
            atol[kb.x_off + j] = rtol * st.scale * solver["state_scale"]
            rel[kb.x_off + j] = relative
    if solver.get("ledger_error", "excluded") == "in_norm":
        atol[lay.ledger:] = rtol * 1.0
        rel[lay.ledger:] = 1.0
    else:
        atol[lay.ledger:] = math.inf
    return atol, rel


def contact_durations(lay):
    """{clearance element: its contact duration pi sqrt(m_eq / k) in s} (where it has one)."""
    out = {}
    for i in lay.clearances:
        kb = lay.kernels[i]
        inert = []
        for bi in kb.ports:
            d = lay.body_dof[bi]
            r = lay.body_ratio[bi]
            inert.append(lay.dofs[d].inertia / r**2 if d >= 0 else math.inf)
        dur = kb.spec.cls.contact_duration(kb.spec.values, *inert)
        if dur:
            out[kb.name] = dur
    return out


def max_step(lay, solver):
    """Step cap: a fraction of the shortest contact of any clearance element."""
    cap = solver.get("max_step") or math.inf
    shortest = min(contact_durations(lay).values(), default=math.inf)
    if shortest < math.inf and solver["max_step_fraction"] > 0.0:
        cap = min(cap, solver["max_step_fraction"] * shortest)
    return cap, shortest


def recorded_signals(lay, record):
    """The signals a run records: ``"all"`` (every output and speed, no positions but the
    system's) or the listed names; an unknown name is a :class:`ModelError` at its line."""
    if record == "all":
        return [s for n, s in lay.signals.items()
                if not (n.endswith(".theta") or n.endswith(".x")) or n.startswith("system.")]
    out = []
    lines = getattr(lay.model, "lines", {})
    for i, name in enumerate(record):
        if name not in lay.signals:
            import difflib

            close = difflib.get_close_matches(name, list(lay.signals), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            if lines.get("record_from"):  # the list came from --set record=[...]
                raise ModelError(f"unknown signal {name!r}{hint} (from --set "
                                 f"{lines['record_from']})", "--set", None, f"record[{i}]")
            raise ModelError(f"unknown signal {name!r}{hint}", lay.model.file,
                             lines.get(f"record[{i}]", lines.get("record")), f"record[{i}]")
        out.append(lay.signals[name])
    return out


def pair_masses(layout):
    """m_eq of every clearance element (kg), from the DOF inertias reflected to its bodies."""
    out = {}
    for i in layout.clearances:
        kb = layout.kernels[i]
        inv = 0.0
        arms = getattr(kb.spec.cls, "lever_arms", None)  # |dX/dtheta| per port, if declared
        arms = (arms(kb.spec.values) if arms else
                [kb.spec.values.get(key, 1.0) for key in ("base_radius_a", "base_radius_b")])
        for bi, R in zip(kb.ports, arms):
            d = layout.body_dof[bi]
            if d < 0:
                continue
            J = layout.dofs[d].inertia / layout.body_ratio[bi] ** 2
            inv += R * R / J
        out[kb.name] = 1.0 / inv if inv > 0 else math.nan
    return out

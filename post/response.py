"""Steady-state forced response to the engine orders and the rattle onset of each idle gear
(``rattle response``; docs/physics.md section 14).

Excitation. The model's blocks with an order law on one body (:func:`engine_blocks`; their
orders add, order by order; ``engine=NAME`` takes one alone): every block that declares its
orders through the block API (core/block.py: ``excitation_orders``, ``order_amplitudes``,
``orders_off``): ``engine`` blocks, ``harmonic_torque`` by angle and plugin blocks; a
``crank_engine`` and a ``harmonic_torque`` by time have none and are named in the refusal.
At the body's speed omega_e the pulsating torque is
T_p = sum_k Re(U_k e^(i o_k theta)) (orders o_k per revolution of the body at the block's
first port). An ``engine`` (blocks/engine.py: ``orders`` per crank revolution, 2, 4, 6 for
a four-stroke four-cylinder; A_k from ``amplitudes`` or the ``amplitude_table``, times the
throttle when ``harmonic_load: throttle``) gives U_k from its own compiled law
(``engine_torque``) at that speed and throttle, by least squares over crank-angle samples,
so that table, throttle and phases are the block's; only its crank-angle phasing is
accepted: the time form is right at omega_ref alone. A ``harmonic_torque`` by angle gives
U_k = A_k e^(i phase_k). Order o_k excites at Omega_k = o_k omega_e (rad/s).

Linear model. At each speed the operating point is the kinematic steady motion
(``initial.steady``, as ``rattle modes --at``), with every backlash ``gear_mesh`` placed in
contact so that the linear model is that of a closed driveline (post/contacts.py, shared
with ``rattle modes`` and ``rattle campbell``):

- an idle gear (a body other than the engine's whose only kinematic coupling is its
  backlash mesh) on the flank its drag presses it against, at the static deflection
  T_D / (R_idle k) of that drag: the idle gear follows its driver, which is what the onset
  criterion assumes. A braking drag (T_D > 0) leaves the gear lagging, on the flank its
  driver pushes; a drag that drives it forward (an idle gear slower than the shaft its
  bearing turns on: T_D < 0 in the outputs) makes it lead, on the other flank;
- a loaded mesh on the flank on which the engine's side drives the other: the part of the
  driveline beyond the mesh is turned kinematically (every body by the same angle referred
  through the speed ratios, so that no spring's twist changes) until the mesh is
  1e-3 b/2 inside its contact (the slope of a closed mesh does not depend on how far).

The Jacobian A of the compiled rhs (post/modes.py, central differences) is taken with the
excitations' orders set to zero and every mesh's tooth-passing variation off (the model
is reloaded by post.modes.linear_model with the blocks' ``orders_off``, for an engine
``amplitudes: 0``, ``amplitude_table: null``, and ``stiffness_harmonics`` and
``te_amplitude`` zeroed), so that A holds the engine's mean-torque slope but not the
angle derivative of the excitation. The input enters the engine body's DOF as
B = ratio / M (a torque on the body). Per order, X = (i Omega I - A)^-1 B U_k; rigid-body
modes are no obstacle at Omega > 0.

Outputs per order and speed: |alpha| = Omega |omega_hat| of every body (rad/s^2), the twist
amplitude |theta_a - theta_b| of every spring-like block (2 rotational ports, speed ratio 1;
rad) and |X| of every gear mesh (m).

Rattle onset (docs/sources.md 4.1). An idle gear i with driver d follows it while the flank
can push it: J_i (R_d / R_i) |alpha_d| < T_D. The ratio

    r = J_i (R_d / R_i) |alpha_d| / |T_D(omega_i, oil)|

predicts rattle where r > 1. T_D is the torque of every block on the idle gear other than
its mesh, from the compiled rhs at the operating point with the mesh in the middle of its
gap (the idle gear at its kinematic speed, the oil as the model's oil block gives it).
Several orders combine as the sum of their ratios: the worst case, where the peaks of the
orders coincide (the true peak of the summed acceleration lies between the largest term
and the sum).

Limits: linear (no gap dynamics: it predicts where rattle starts, not how strong it is);
a mesh inside a kinematic loop is left in the contact state it has; the drive flank of the
loaded meshes assumes the engine drives (no overrun); the idle gear must be its own
degree of freedom.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from ..core.block import ROT, ParamError
from ..core.codegen import compile_system
from ..core.errors import ModelError
from ..core.run import prepare
from ..core.system import initial_state, initial_work
from .contacts import (Point, driving_body, idle_gears, kinematic_blocks, mesh_X,
                       place_contacts)
from .modes import contact_states, jacobian, linear_model, operating_point

@dataclass
class Response:
    """The forced response of a model over a speed grid (see the module docstring)."""

    model: object
    engine: str
    orders: np.ndarray
    omega: np.ndarray  # engine speeds, rad/s
    torque_amplitude: np.ndarray  # (order, speed) N m, |U_k|
    bodies: list
    alpha: np.ndarray  # (order, speed, body) rad/s^2
    springs: list
    twist: np.ndarray  # (order, speed, spring) rad
    meshes: list
    mesh_X: np.ndarray  # (order, speed, mesh) m
    idle: list  # IdleGear
    drag: np.ndarray  # (speed, idle) N m: > 0 brakes the idle gear, < 0 drives it forward
    inertia_torque: np.ndarray  # (order, speed, idle) N m, J_i (R_d / R_i) |alpha_d|
    contacts: dict = field(default_factory=dict)  # at the first speed, as linearised

    @property
    def ratio(self):
        """(order, speed, idle) onset ratio per order."""
        return self.inertia_torque / np.abs(self.drag)[None, :, :]

    @property
    def ratio_sum(self):
        """(speed, idle) the orders' ratios summed (worst case)."""
        return self.ratio.sum(axis=0)

    def onset(self):
        """{idle gear: engine speed (rad/s) where the summed ratio first reaches 1, linearly
        interpolated; -inf if it is above 1 at the lowest speed, None if it never is}."""
        out = {}
        r = self.ratio_sum
        for j, g in enumerate(self.idle):
            above = np.nonzero(r[:, j] >= 1.0)[0]
            if not above.size:
                out[g.name] = None
            elif above[0] == 0:
                out[g.name] = -math.inf
            else:
                i = above[0]
                r0, r1 = r[i - 1, j], r[i, j]
                w0, w1 = self.omega[i - 1], self.omega[i]
                out[g.name] = w0 + (1.0 - r0) * (w1 - w0) / (r1 - r0)
        return out


def exciters(model):
    """The blocks of ``model`` with an order law (core/block.py ``excitation_orders``):
    ``engine`` blocks, ``harmonic_torque`` by angle, plugin blocks that declare orders."""
    return [s for s in model.blocks.values() if s.cls.excitation_orders(s.values)]


def body_of(spec):
    """The body an order excitation acts on: the one at its first port."""
    return spec.connect[spec.cls.ports[0].name]


def engine_blocks(model, name=None):
    """The order excitations of the response: ``name`` alone (``--engine``), else every one
    when they all drive one body (a part-load engine's gas torque, idle governor and
    inertia torque together), else those on the ``initial.steady`` body."""
    found = exciters(model)
    if name is not None:
        spec = model.blocks.get(name)
        if spec is None or spec not in found:
            listed = ", ".join(s.name for s in found) or "none"
            raise ModelError(f"no engine block {name!r} (nor another block with an order "
                             f"law; the model's: {listed})", model.file, None, "--engine")
        chosen = [spec]
    elif not found:
        raise ModelError("the forced response needs a block with an order law (engine, "
                         "harmonic_torque by angle, or a plugin that declares its orders: "
                         "Block.excitation_orders)" + _why_none(model), model.file, None,
                         "blocks")
    else:
        flanges = {body_of(s) for s in found}
        steady = model.initial.get("steady")
        chosen = found if len(flanges) == 1 else \
            [s for s in found if steady and body_of(s) == steady[0]]
        if not chosen:
            listed = ", ".join(f"{s.name} on {body_of(s)}" for s in found)
            raise ModelError(f"the excitations drive several bodies ({listed}) and none "
                             f"drives the initial.steady body: choose one with --engine NAME",
                             model.file, None, "--engine")
    return chosen


def _why_none(model):
    """Why the model's sources have no order law, where it is worth saying."""
    crank = [s.name for s in model.blocks.values() if s.cls.name == "crank_engine"]
    timed = [s.name for s in model.blocks.values() if s.cls.name == "harmonic_torque"]
    why = ""
    if crank:
        why += (f"; {', '.join(crank)} is a crank_engine, whose torque comes from the "
                f"cylinder pressure and the slider-crank, not from given orders")
    if timed:
        why += f"; {', '.join(timed)} is a harmonic_torque by time (orders of time)"
    return why


def order_indices(specs, orders, file):
    """Per requested order, the index of that order among each excitation's orders (None
    where one lacks it); bad input if none has it."""
    out = []
    for o in orders:
        row = []
        for spec in specs:
            hit = [k for k, h in enumerate(spec.cls.excitation_orders(spec.values))
                   if math.isclose(h, o, rel_tol=1e-9, abs_tol=1e-12)]
            row.append(hit[0] if hit else None)
        if all(k is None for k in row):
            listed = ", ".join(f"{h:g}" for h in sorted(
                {h for s in specs for h in s.cls.excitation_orders(s.values)}))
            who = (f"{specs[0].name} has" if len(specs) == 1
                   else f"none of the excitations ({', '.join(s.name for s in specs)}) has")
            raise ModelError(f"{who} no order {o:g} (its orders: {listed or 'none'})", file,
                             specs[0].line, f"blocks.{specs[0].name}.orders"
                             if len(specs) == 1 else "--orders")
        out.append(row)
    return out


def order_amplitudes(spec, omega_e, inputs, file=None):
    """The block's complex amplitudes U_k (N m) at speed omega_e (its order law,
    core/block.py ``order_amplitudes``); its ParamError as bad input at the block."""
    try:
        U = np.asarray(spec.cls.order_amplitudes(spec.values, omega_e, inputs), complex)
    except ParamError as exc:
        raise ModelError(str(exc), file, spec.line, f"blocks.{spec.name}.{exc.field}") \
            from None
    n = len(spec.cls.excitation_orders(spec.values))
    if U.shape != (n,) or not np.all(np.isfinite(U)):
        raise ModelError(f"its order_amplitudes gave {U.shape[0] if U.ndim else 0} values "
                         f"(finite: {bool(np.all(np.isfinite(U)))}) for {n} orders", file,
                         spec.line, f"blocks.{spec.name}")
    return U


def forced_response(model, orders, omega, engine=None):
    """The :class:`Response` of ``model`` to the engine ``orders`` at the engine speeds
    ``omega`` (rad/s, an increasing array); ``engine``: one engine block by name (default:
    see :func:`engine_blocks`)."""
    specs = engine_blocks(model, engine)
    idx = order_indices(specs, orders, model.file)
    if not model.initial.get("steady"):
        raise ModelError("the forced response needs a model with initial.steady (the speed "
                         "grid sets the speed of its steady motion)", model.file, None,
                         "initial.steady")
    for spec in specs:  # a law the values do not give (the engine's time phasing): now
        kb_inputs = [sig.default if sig.default is not None else 0.0 for sig in spec.cls.inputs]
        order_amplitudes(spec, float(omega[0]), kb_inputs, model.file)
    engine_body = body_of(specs[0])
    idle = idle_gears(model, driving_body(model))
    for g in idle:
        acting = [n for n, b in model.blocks.items() if n != g.mesh
                  and g.name in b.connect.values()]
        if not acting:
            raise ModelError(f"idle gear {g.name!r} has no drag block (nothing acts on it but "
                             f"its mesh {g.mesh!r}): the onset criterion compares its inertia "
                             f"torque with its drag", model.file, model.blocks[g.name].line,
                             f"blocks.{g.name}")
    lin = linear_model(model, exciters(model))
    lay, mod = prepare(lin)
    compile_system(mod)
    t = float(lin.scenario.get("t_start", 0.0))
    e_bi = lay.body_index[engine_body]
    e_dof = lay.body_dof[e_bi]
    if e_dof < 0:
        raise ModelError(f"the engine's body {engine_body!r} is fixed", model.file,
                         specs[0].line, f"blocks.{specs[0].name}.connect")
    kernels = {k.name: k for k in lay.kernels}
    names = [b for b in lay.bodies if lay.body_dof[lay.body_index[b]] >= 0
             and lay.body_kind[b] == ROT]
    springs = [n for n in kinematic_blocks(lin) if lin.blocks[n].cls.name != "gear_mesh"
               and lin.blocks[n].cls.speed_ratio(lin.blocks[n].values) == 1.0
               and all(lay.body_kind[b] == ROT for b in lin.blocks[n].connect.values())]
    meshes = [n for n in kinematic_blocks(lin) if lin.blocks[n].cls.name == "gear_mesh"]
    no, ns = len(idx), len(omega)
    out = dict(U=np.zeros((no, ns)), alpha=np.zeros((no, ns, len(names))),
               twist=np.zeros((no, ns, len(springs))), X=np.zeros((no, ns, len(meshes))),
               drag=np.zeros((ns, len(idle))), inertia=np.zeros((no, ns, len(idle))))
    n = lay.ledger
    contacts = {}
    for s, w_target in enumerate(omega):
        pt = _operating_point(lin, lay, engine_body, w_target)
        y, placed = place_contacts(lin, lay, mod, t, pt.y, "locked")
        idle = placed.idle_gears  # with their J
        for j, (g, T_D) in enumerate(zip(idle, placed.drags)):
            if not abs(T_D) > 0.0 or not math.isfinite(T_D):
                raise ModelError(
                    f"idle gear {g.name!r} has no drag at {w_target * 30 / math.pi:.1f} rpm "
                    f"(the torque on it apart from its mesh is {T_D:.4g} N m): the onset "
                    f"criterion compares its inertia torque with its drag", model.file,
                    model.blocks[g.name].line, f"blocks.{g.name}")
            out["drag"][s, j] = T_D
        A, _ = jacobian(lay, mod, y, t)
        if s == 0:
            contacts = contact_states(lay, mod, y, t)
        pt = Point(lay, y)
        w_e = pt.omega(engine_body)
        U_all = []
        for spec in specs:
            kb = kernels[spec.name]
            u = placed.work[lay.w_U + kb.u_off:lay.w_U + kb.u_off + kb.u_len]
            U_all.append(order_amplitudes(spec, w_e, np.array(u, float), model.file))
        B = input_column(lay, mod, y, t, e_bi)
        for o, row in enumerate(idx):
            Omega = orders[o] * w_e
            U = sum(U_all[e][k] for e, k in enumerate(row) if k is not None)
            out["U"][o, s] = abs(U)
            Xs = _solve(1j * Omega * np.eye(n) - A, B * U)
            th = {b: _body_amp(lay, Xs, b, 0) for b in lay.bodies}
            for m, b in enumerate(names):
                out["alpha"][o, s, m] = Omega * abs(_body_amp(lay, Xs, b, lay.ndof))
            for m, sp in enumerate(springs):
                c = lin.blocks[sp].connect
                pa, pb = (c[p.name] for p in lin.blocks[sp].cls.ports)
                out["twist"][o, s, m] = abs(th[pa] - th[pb])
            amp = Point(lay, Xs)  # the complex amplitudes as a state: mesh_X applies
            for m, ms in enumerate(meshes):
                out["X"][o, s, m] = abs(mesh_X(amp, lin.blocks[ms]))
            for j, g in enumerate(idle):
                a_d = Omega * abs(_body_amp(lay, Xs, g.driver, lay.ndof))
                out["inertia"][o, s, j] = g.J * (g.R_drive / g.R_idle) * a_d
    return Response(model=model, engine=", ".join(s.name for s in specs),
                    orders=np.asarray(orders, dtype=float),
                    omega=np.asarray(omega, dtype=float), torque_amplitude=out["U"],
                    bodies=names, alpha=out["alpha"], springs=springs, twist=out["twist"],
                    meshes=meshes, mesh_X=out["X"], idle=idle, drag=out["drag"],
                    inertia_torque=out["inertia"], contacts=contacts)


def input_column(lay, mod, y, t, body):
    """d(ydot)/dT over the dynamic states for a torque T on ``body``: ratio / M in the
    speed of its DOF (as the rhs adds it), and where a block that solves that body's
    equation of motion acts on it (``reads_port_torque``: a pendulum absorber, whose
    pendulums feel the body's acceleration at once), that block's own response to the
    torque, from its kernel called with the torque at the body moved by +-1 N m (its law
    is linear in that torque)."""
    from ..core.jit import materialize
    from .evaluate import rhs_at as _call

    n = lay.ledger
    d = lay.body_dof[body]
    B = np.zeros(n)
    B[lay.ndof + d] = lay.p[lay.p_ratio + body] * lay.p[lay.p_invm + d]
    readers = [kb for kb in lay.kernels if kb.spec.cls.reads_port_torque and body in kb.ports]
    if not readers:
        return B
    W = _call(lay, mod, t, np.array(y, dtype=float), lay.p.copy(), np.zeros(lay.n_states),
              initial_work(lay))
    nb = len(lay.bodies)
    theta, omega = W[:nb].copy(), W[nb:2 * nb].copy()
    for kb in readers:
        kernel = materialize(kb.spec.cls.kernels_for(kb.spec.values)[0])
        out = []
        for T in (1.0, -1.0):
            tau = np.zeros(nb)
            tau[body] = T
            dx = np.zeros(kb.x_len)
            kernel(t, theta, omega, np.array(kb.ports, dtype=np.int64),
                   lay.p[kb.p_off:kb.p_off + kb.p_len].copy(),
                   np.array(y[kb.x_off:kb.x_off + kb.x_len], dtype=float), dx,
                   W[lay.w_U + kb.u_off:lay.w_U + kb.u_off + kb.u_len].copy(),
                   np.zeros(kb.y_len), tau, np.zeros(3))
            out.append((tau[body], dx))
        B[lay.ndof + d] *= (out[0][0] - out[1][0]) / 2.0
        B[kb.x_off:kb.x_off + kb.x_len] = (out[0][1] - out[1][1]) / 2.0
    return B


def _solve(Z, b):
    """Z^-1 b; for a Z that is singular (an undamped mode exactly at the forcing frequency
    that the input does not reach: identical undamped pendulums of an absorber swinging
    against each other at its tuned order) the least-squares solution of least norm,
    which leaves that mode at rest."""
    try:
        return np.linalg.solve(Z, b)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(Z, b, rcond=None)[0]


def _body_amp(lay, Xs, body, offset):
    bi = lay.body_index[body]
    d = lay.body_dof[bi]
    return lay.body_ratio[bi] * Xs[offset + d] if d >= 0 else 0.0


def _operating_point(model, lay, engine_body, w_target, tries=3):
    """The steady motion with the engine body at w_target (rad/s): the steady body's speed
    is scaled by the ratio found (exact after one step; the steady body may be another)."""
    at = w_target
    for _ in range(tries):
        operating_point(model, at)
        pt = Point(lay, initial_state(lay))
        w_e = pt.omega(engine_body)
        if w_e == 0.0:
            raise ModelError(f"the engine's body {engine_body!r} does not turn in the steady "
                             f"motion of {model.initial['steady'][0]!r}", model.file, None,
                             "initial.steady")
        if math.isclose(w_e, w_target, rel_tol=1e-12):
            return pt
        at *= w_target / w_e
    raise ModelError(f"the steady motion does not put the engine's body {engine_body!r} at "
                     f"{w_target:.6g} rad/s (it turns at {w_e:.6g} rad/s after {tries} "
                     f"corrections of the speed of {model.initial['steady'][0]!r})",
                     model.file, None, "initial.steady")


def table(res):
    """The text table of ``rattle response``."""
    rpm = 30.0 / math.pi
    orders = ", ".join(f"{o:g}" for o in res.orders)
    kinds = sorted({res.model.blocks[n].cls.name for n in res.engine.split(", ")
                    if n in res.model.blocks})
    lines = [f"model {res.model.name}: forced response to {res.engine} "
             f"({', '.join(kinds) or 'excitation'}), orders {orders} (per revolution of the "
             f"excited body; Omega = order x omega_e)"]
    lines.append("idle gears (onset ratio J (R_drive / R_idle) |alpha_drive| / T_drag"
                 + (", summed over the orders: worst case" if len(res.orders) > 1 else "")
                 + "):")
    for g in res.idle:
        lines.append(f"  {g.name:<10} driven by {g.driver} through {g.mesh}: J = {g.J:.4g} "
                     f"kg m^2, R_drive / R_idle = {g.R_drive / g.R_idle:.6g}")
    head = f"{'speed rpm':>10}" + "".join(f"  {g.name + ' ratio':>14}  {g.name + ' T_D N m':>14}"
                                           for g in res.idle)
    lines.append(head)
    r = res.ratio_sum
    for s, w in enumerate(res.omega):
        lines.append(f"{w * rpm:10.1f}" + "".join(f"  {r[s, j]:14.4g}  {res.drag[s, j]:14.4g}"
                                                  for j in range(len(res.idle))))
    if not res.idle:
        lines.append("no idle gear (a body whose only kinematic coupling is one gear_mesh "
                     "with backlash): no onset ratio")
        return "\n".join(lines)
    lines.append("rattle onset (ratio first >= 1):")
    for name, w in res.onset().items():
        if w is None:
            text = f"none up to {res.omega[-1] * rpm:.1f} rpm"
        elif w == -math.inf:
            text = f"at or below {res.omega[0] * rpm:.1f} rpm (the lowest speed)"
        else:
            text = f"{w * rpm:.1f} rpm"
        lines.append(f"  {name:<10} {text}")
    return "\n".join(lines)


def write_h5(res, path, group="response"):
    """Write the curves to ``path`` (HDF5), group ``group``, with units attributes, on the
    dimensions ``order``, ``speed`` (rad/s), ``body``, ``spring``, ``mesh`` and
    ``idle_gear``."""
    from .h5out import axis, dataset as ds, group as h5group, names, strings

    onset = res.onset()
    with h5group(path, group) as g:
        g.attrs["model"] = str(res.model.name)
        g.attrs["engine"] = res.engine
        g.attrs["combination"] = "sum of the orders' ratios (worst case)"
        axis(g, "speed", res.omega, "rad/s", "engine speed omega_e")
        axis(g, "order", res.orders, "1", "engine order per crank revolution")
        names(g, "body", res.bodies, "body (its angular acceleration)")
        names(g, "spring", res.springs, "spring (its twist)")
        names(g, "mesh", res.meshes, "gear mesh (its displacement)")
        names(g, "idle_gear", [i.name for i in res.idle], "idle gear")
        strings(g, "driver", [i.driver for i in res.idle], "the body that drives each idle "
                "gear", ("idle_gear",))
        osb = ("order", "speed")
        ds(g, "torque_amplitude", res.torque_amplitude, "N m",
           "engine harmonic amplitude |U| (order, speed)", osb)
        ds(g, "alpha", res.alpha, "rad/s^2", "angular acceleration amplitude (order, speed, body)",
           osb + ("body",))
        ds(g, "twist", res.twist, "rad", "twist amplitude (order, speed, spring)",
           osb + ("spring",))
        ds(g, "mesh_displacement", res.mesh_X, "m", "mesh displacement amplitude |X| "
           "(order, speed, mesh)", osb + ("mesh",))
        ds(g, "drag_torque", res.drag, "N m", "drag torque on the idle gear (speed, idle)",
           ("speed", "idle_gear"))
        ds(g, "inertia_torque", res.inertia_torque, "N m",
           "J_idle (R_drive / R_idle) |alpha_drive| (order, speed, idle)", osb + ("idle_gear",))
        ds(g, "onset_ratio", res.ratio, "1", "inertia torque / drag torque (order, speed, idle)",
           osb + ("idle_gear",))
        ds(g, "onset_ratio_sum", res.ratio_sum, "1", "onset ratio summed over the orders "
           "(speed, idle)", ("speed", "idle_gear"))
        ds(g, "onset_speed", np.array([np.nan if w is None else w for w in onset.values()]),
           "rad/s", "engine speed where the summed ratio first reaches 1 (nan: never, "
           "-inf: at the lowest speed)", ("idle_gear",))


def plot(res, path):
    """The summed onset ratio of each idle gear vs engine speed (PNG)."""
    from .report import require_matplotlib

    Figure, Canvas = require_matplotlib()
    fig = Figure(figsize=(7.0, 4.0), layout="constrained")
    Canvas(fig)
    ax = fig.add_subplot()
    rpm = res.omega * 30.0 / math.pi
    for j, g in enumerate(res.idle):
        ax.plot(rpm, res.ratio_sum[:, j], label=g.name)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xlabel("engine speed (rpm)")
    ax.set_ylabel("onset ratio J (R_d/R_i) |alpha_d| / T_D (1)")
    orders = ", ".join(f"{o:g}" for o in res.orders)
    ax.set_title(f"{res.model.name}: orders {orders}" + (" (summed)" if len(res.orders) > 1 else ""))
    ax.set_yscale("log")
    if res.idle:
        ax.legend()
    fig.savefig(path, dpi=120)

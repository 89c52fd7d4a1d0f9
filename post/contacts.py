"""Where the backlash meshes sit in a linearisation (``rattle response``, ``rattle modes``,
``rattle campbell``; docs/physics.md sections 14 and 14.3).

A linear model of a driveline is only meaningful with its meshes in a definite contact
state: a mesh in its gap has no stiffness, one on its flank's kink is straddled at half of
it. Starting from the kinematic steady motion (every body at its kinematic speed):

- an idle gear (a body other than the driving one whose only kinematic coupling is its
  backlash mesh) is first put in the middle of its gap, where the mesh transmits nothing,
  and its drag T_D (the torque of every other block on it) is read from the compiled rhs.
  Locked, it is then turned onto the flank its drag presses it against, at the static
  deflection T_D / (R_idle k): a braking drag (T_D > 0) leaves it lagging, pushed by its
  driver; a drag that drives it forward (T_D < 0) makes it lead, on the other flank; with no
  drag it rests on its driver's flank 1e-3 b/2 deep. Free, it stays mid-gap;
- every other gear_mesh (a loaded mesh) is closed on the flank on which the driving body's
  side drives the other: the part of the driveline beyond the mesh is turned kinematically
  (every body by the same angle referred through the speed ratios, so that no spring's
  twist changes) until the mesh is 1e-3 b/2 inside its contact (the slope of a closed mesh
  does not depend on how far). A mesh inside a kinematic loop is left as it is.

"Kinematically" means by the blocks' own speed ratios (``speed_ratio``: omega_b / omega_a
of a spring, a mesh, a coupling), walked over the graph from the mesh's body, not by the
speeds of the operating point: a driveline at rest (a launch from standstill) is placed as
well as one at speed.

The driving body is the flange of the model's one ``engine`` (or ``crank_engine``, or
``electric_machine``) block, else the ``initial.steady`` body; the drive flank assumes that
it drives (no overrun).
"""
from dataclasses import dataclass, field
import math

import numpy as np

from ..core.errors import ModelError
from ..core.system import initial_work
from .evaluate import rhs_at

LOADED_DEPTH = 1e-3  # how far inside its contact a loaded mesh is placed, in units of b/2
CLOSED_NO_BACKLASH = 1e-9  # m: the same for a mesh without backlash (off its kink)
ENGINE_TYPES = ("engine", "crank_engine", "electric_machine")
IDLE_CHOICES = ("locked", "free")


@dataclass
class IdleGear:
    name: str  # the idle gear's body
    driver: str
    mesh: str
    R_drive: float  # m
    R_idle: float  # m
    J: float  # kg m^2, the idle gear's own inertia
    flank: int  # +1: the idle gear is port b of its mesh, -1: it is port a


@dataclass
class Placement:
    """How the contacts of one operating point were placed."""

    driving_body: str = None  # None: nothing placed (no engine block, no steady body)
    idle: str = "locked"
    idle_gears: list = field(default_factory=list)  # IdleGear
    drags: list = field(default_factory=list)  # N m per idle gear (> 0 brakes it)
    in_loop: list = field(default_factory=list)  # meshes left as they were
    work: np.ndarray = None  # the work vector of the rhs call with the idle gears mid-gap

    def describe(self):
        if self.driving_body is None:
            return ("contacts as in the initial state (no engine block or initial.steady body "
                    "says which side drives)")
        text = f"loaded meshes closed on the drive flank (driven from {self.driving_body})"
        if self.idle_gears:
            names = ", ".join(g.name for g in self.idle_gears)
            text += ("; idle gears locked on the flank their drag presses them against: "
                     if self.idle == "locked" else "; idle gears free, mid-gap: ") + names
        if self.in_loop:
            text += ("; in a kinematic loop (or beyond a held member), left as they were: "
                     + ", ".join(self.in_loop))
        return text


def driving_body(model):
    """The flange of the model's one engine block (or electric machine), else the
    initial.steady body, else None."""
    engines = [s for s in model.blocks.values() if s.cls.name in ENGINE_TYPES]
    if len(engines) == 1:
        return engines[0].connect["flange"]
    steady = model.initial.get("steady")
    return steady[0] if steady else None


def kinematic_blocks(model):
    """2-port blocks with a speed ratio between two bodies (springs, meshes, couplings)."""
    bodies = model.bodies()
    out = []
    for name, spec in model.blocks.items():
        if len(spec.cls.ports) != 2 or name in bodies:
            continue
        if spec.cls.speed_ratio(spec.values) is None:
            continue
        if all(b in bodies for b in spec.connect.values()):
            out.append(name)
    return out


def relation_blocks(model):
    """Blocks of three or more ports whose bodies' speeds are related linearly in steady
    motion (``speed_relation``: a planet mesh, a differential): {name: coefficients}, the
    coefficients c of sum_i c_i omega_i = 0 in port order, also dX/dtheta of a clearance
    block's X."""
    out = {}
    for name, spec in model.blocks.items():
        rel = getattr(spec.cls, "speed_relation", None)
        if rel is not None and len(spec.cls.ports) > 2:
            out[name] = tuple(rel(spec.values))
    return out


def idle_gears(model, engine_body):
    """The idle gears: a body other than the engine's whose only kinematic coupling (a
    2-port block with a speed ratio, or a block with a speed relation) is one backlash
    gear_mesh (port b first)."""
    kin = kinematic_blocks(model)
    count = {}
    for name in kin + list(relation_blocks(model)):
        for b in model.blocks[name].connect.values():
            count[b] = count.get(b, 0) + 1
    out = []
    for name in kin:
        spec = model.blocks[name]
        if spec.cls.name != "gear_mesh" or not spec.values["backlash"] > 0:
            continue
        a, b = spec.connect["a"], spec.connect["b"]
        Ra, Rb = spec.values["base_radius_a"], spec.values["base_radius_b"]
        for idle, drv, Ri, Rd, flank in ((b, a, Rb, Ra, 1), (a, b, Ra, Rb, -1)):
            if count.get(idle) == 1 and idle != engine_body:
                out.append(IdleGear(idle, drv, name, Rd, Ri, 0.0, flank))
                break
    return out


def check_idle_dofs(model, lay, idle):
    """Each idle gear must be a DOF of its own (it is turned alone); sets its J."""
    for g in idle:
        bi = lay.body_index[g.name]
        d = lay.body_dof[bi]
        if d < 0 or len(lay.dofs[d].bodies) != 1:
            raise ModelError(f"idle gear {g.name!r} must be a degree of freedom of its own",
                             model.file, model.blocks[g.name].line, f"blocks.{g.name}")
        g.J = lay.dofs[d].inertia / lay.body_ratio[bi] ** 2


class Point:
    """Body angles, speeds and shifts of one operating point (state vector y)."""

    def __init__(self, lay, y):
        self.lay = lay
        self.y = y

    def theta(self, body):
        bi = self.lay.body_index[body]
        d = self.lay.body_dof[bi]
        return self.lay.body_ratio[bi] * self.y[d] if d >= 0 else 0.0

    def omega(self, body):
        bi = self.lay.body_index[body]
        d = self.lay.body_dof[bi]
        return self.lay.body_ratio[bi] * self.y[self.lay.ndof + d] if d >= 0 else 0.0

    def turn(self, ratios, dtheta):
        """Turn the bodies of ``ratios`` ({body: its speed ratio to the base body}, see
        :func:`kinematic_ratios`) kinematically: each by dtheta times its ratio, so that
        no twist inside the group changes."""
        done = set()
        for b, r in ratios.items():
            bi = self.lay.body_index[b]
            d = self.lay.body_dof[bi]
            if d < 0 or d in done:
                continue
            done.add(d)
            self.y[d] += dtheta * r / self.lay.body_ratio[bi]


def kinematic_ratios(model, G, base):
    """{body: omega_body / omega_base} of every body reached from ``base`` over the edges
    of ``G`` (a graph of bodies whose edges are keyed by kinematic block name), from each
    block's ``speed_ratio`` (omega of its second port over its first's). Where the group
    holds a block with a speed relation (a differential: one equation among three bodies),
    the ratios are the least-norm solution of all the group's relations with the base at 1
    (a differential's two sides turn alike when nothing else tells them apart)."""
    relations = relation_blocks(model)
    if any(key in relations for _, _, key in G.edges(nx_component(G, base), keys=True)):
        return _solved_ratios(model, G, base, relations)
    ratios = {base: 1.0}
    stack = [base]
    while stack:
        a = stack.pop()
        for _, nb, key in G.edges(a, keys=True):
            if nb in ratios or key in relations:
                continue
            spec = model.blocks[key]
            r = spec.cls.speed_ratio(spec.values)
            if not r:
                continue
            first = spec.connect[spec.cls.ports[0].name]
            ratios[nb] = ratios[a] * r if first == a else ratios[a] / r
            stack.append(nb)
    return ratios


def nx_component(G, base):
    import networkx as nx

    return nx.node_connected_component(G, base)


def _solved_ratios(model, G, base, relations):
    comp = sorted(nx_component(G, base))
    col = {b: j for j, b in enumerate(comp)}
    rows = []
    for key in {k for _, _, k in G.edges(comp, keys=True)}:
        spec = model.blocks[key]
        bodies = [spec.connect[p.name] for p in spec.cls.ports]
        if key in relations:
            rows.append(dict(zip(bodies, relations[key])))
        else:
            r = spec.cls.speed_ratio(spec.values)
            if r:
                rows.append({bodies[1]: 1.0, bodies[0]: -r})
    rows.append({base: 1.0})
    A = np.zeros((len(rows), len(comp)))
    rhs = np.zeros(len(rows))
    rhs[-1] = 1.0
    for i, row in enumerate(rows):
        for b, c in row.items():
            A[i, col[b]] += c
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    return {b: float(sol[j]) for b, j in col.items()}


def mesh_X(pt, spec):
    v = spec.values
    return (v["base_radius_a"] * pt.theta(spec.connect["a"])
            - v["base_radius_b"] * pt.theta(spec.connect["b"]))


def close_loaded_meshes(model, pt, engine_body, idle_meshes):
    """Put every gear_mesh that is not an idle gear's, and every clearance block with a
    speed relation (a differential's spider mesh, a planet mesh), on the flank on which the
    engine's side drives; returns those in a kinematic loop (or that cannot be placed, see
    :func:`close_relation_block`), left as they are."""
    import networkx as nx

    kin = kinematic_blocks(model)
    relations = relation_blocks(model)
    G = nx.MultiGraph()
    G.add_nodes_from(model.bodies())
    for name in kin:
        spec = model.blocks[name]
        G.add_edge(spec.connect[spec.cls.ports[0].name], spec.connect[spec.cls.ports[1].name],
                   key=name)
    for name in relations:
        spec = model.blocks[name]
        bodies = [spec.connect[p.name] for p in spec.cls.ports]
        for b in bodies[1:]:  # a star: the block joins all its bodies
            G.add_edge(bodies[0], b, key=name)
    left = []
    for name in kin:
        spec = model.blocks[name]
        if spec.cls.name != "gear_mesh" or name in idle_meshes:
            continue
        a, b = spec.connect["a"], spec.connect["b"]
        H = G.copy()
        H.remove_edge(a, b, key=name)
        side = nx.node_connected_component(H, engine_body)
        half = 0.5 * spec.values["backlash"]
        depth = LOADED_DEPTH * half if half > 0 else CLOSED_NO_BACKLASH
        X = mesh_X(pt, spec)
        v = spec.values
        if a in side and b not in side:  # a drives: X = half + depth, turn b's side
            target = half + depth
            pt.turn(kinematic_ratios(model, H, b), -(target - X) / v["base_radius_b"])
        elif b in side and a not in side:  # b drives: X = -(half + depth), turn a's side
            target = -(half + depth)
            pt.turn(kinematic_ratios(model, H, a), (target - X) / v["base_radius_a"])
        else:
            left.append(name)
    for name, grad in relations.items():
        spec = model.blocks[name]
        if spec.cls.clearance_kernel is None:
            continue
        if not close_relation_block(model, pt, G, engine_body, name, grad):
            left.append(name)
    return left


def close_relation_block(model, pt, G, engine_body, name, grad):
    """Close one clearance block with a speed relation (X = sum_i g_i theta_i, g its
    coefficients) on the flank its engine side drives, by turning the other side
    kinematically. The engine's side drives on X > 0 when the power it gives the block in
    forward motion, F sum_near g_i omega_i (omega_i by the speed ratios from the engine),
    is positive for F > 0. False where it cannot say or do it: a kinematic loop (the
    block's other ports are not one group apart from the engine), a far side that is held
    (a planet mesh with a fixed ring: turned kinematically, the engine's side keeps its X),
    or no power through it at the ratios (a held member's mesh)."""
    import networkx as nx

    spec = model.blocks[name]
    bodies = [spec.connect[p.name] for p in spec.cls.ports]
    H = G.copy()
    H.remove_edges_from([(u, w, k) for u, w, k in G.edges(keys=True) if k == name])
    side = nx.node_connected_component(H, engine_body)
    near = [i for i, b in enumerate(bodies) if b in side]
    far = [i for i, b in enumerate(bodies) if b not in side]
    if not near or not far:
        return False
    ratios = kinematic_ratios(model, H, bodies[far[0]])
    if any(bodies[i] not in ratios for i in far):
        return False  # the far ports are not one group
    slope = sum(grad[i] * ratios[bodies[i]] for i in far
                if pt.lay.body_dof[pt.lay.body_index[bodies[i]]] >= 0)
    drive = kinematic_ratios(model, H, engine_body)
    terms = [grad[i] * drive.get(bodies[i], math.nan) for i in near]
    power = sum(terms)
    scale = max(abs(a) for a in terms)
    if slope == 0.0 or not math.isfinite(power) or not abs(power) > 1e-9 * scale:
        return False
    half = 0.5 * spec.values.get("backlash", 0.0)
    depth = LOADED_DEPTH * half if half > 0 else CLOSED_NO_BACKLASH
    target = math.copysign(half + depth, power)
    X = sum(g * pt.theta(b) for g, b in zip(grad, bodies))
    pt.turn(ratios, (target - X) / slope)
    return True


def set_idle_X(pt, g, spec, X_target):
    """Turn the idle gear alone so that its mesh's X is X_target."""
    X = mesh_X(pt, spec)
    # X = R_a theta_a - R_b theta_b: the idle gear is b (flank +1) or a (flank -1)
    pt.turn({g.name: 1.0}, -g.flank * (X_target - X) / g.R_idle)


def idle_drags(model, lay, mod, t, pt, idle):
    """(W, T_D): every idle gear put mid-gap, then one rhs call; T_D per idle gear is the
    braking (> 0) or driving (< 0) torque of everything on it but its mesh (N m); an idle
    gear at rest counts forward rotation as its direction."""

    for g in idle:
        set_idle_X(pt, g, model.blocks[g.mesh], 0.0)  # mid-gap: the mesh transmits nothing
    W = rhs_at(lay, mod, t, pt.y, lay.p.copy(), np.zeros(lay.n_states), initial_work(lay))
    drags = []
    for g in idle:
        w_i = pt.omega(g.name)
        drags.append(-math.copysign(1.0, w_i) * W[lay.w_tau + lay.body_index[g.name]])
    return W, drags


def lock_idle_gears(model, pt, idle, drags):
    """Each idle gear onto the flank its drag presses it against, at the drag's static
    deflection T_D / (R_idle k); with no drag on its driver's flank, 1e-3 b/2 deep."""
    for g, T_D in zip(idle, drags):
        v = model.blocks[g.mesh].values
        half = 0.5 * v["backlash"]
        if T_D != 0.0 and math.isfinite(T_D):
            # a braked gear lags: its driver pushes it (flank g.flank); a gear driven by its
            # drag leads and rests on the other flank
            side = g.flank * (1 if T_D > 0 else -1)
            depth = half + abs(T_D) / (g.R_idle * v["k"])
        else:
            side, depth = g.flank, half * (1.0 + LOADED_DEPTH)
        set_idle_X(pt, g, model.blocks[g.mesh], side * depth)


def place_contacts(model, lay, mod, t, y, idle="locked", body=None):
    """(y placed, :class:`Placement`): the operating point ``y`` (a copy) with the loaded
    meshes closed and the idle gears locked or free (see the module docstring), driven from
    ``body`` (default :func:`driving_body`). The Placement has the idle gears (their J set),
    their drags and the work vector of the mid-gap rhs call."""
    if idle not in IDLE_CHOICES:
        raise ModelError(f"expected locked or free, got {idle!r}", None, None, "--idle")
    body = driving_body(model) if body is None else body
    if body is None:
        return np.array(y, dtype=float), Placement(idle=idle)
    pt = Point(lay, np.array(y, dtype=float))
    gears = idle_gears(model, body)
    check_idle_dofs(model, lay, gears)
    W, drags = idle_drags(model, lay, mod, t, pt, gears)
    if idle == "locked":
        lock_idle_gears(model, pt, gears, drags)
    left = close_loaded_meshes(model, pt, body, {g.mesh for g in gears})
    return pt.y, Placement(driving_body=body, idle=idle, idle_gears=gears, drags=drags,
                           in_loop=left, work=W)

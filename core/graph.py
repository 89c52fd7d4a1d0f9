"""The system graph (networkx): bodies, couplings, degrees of freedom, signal order.

The graph is bipartite: a node per body and a node per non-body block, an edge per
connected port. Constraint blocks (rigid couplings, ideal gears) merge the bodies they join
into one degree of freedom (DOF): theta_body = ratio_body * q_dof. The merged inertia is
M = sum ratio^2 J (reflected inertia). A kinematic loop whose ratios disagree is an error.
A DOF that holds a translational body (a car with a wheel merged through a rolling
constraint) is translational, whatever the order of the file: its reference body (ratio 1,
the name of its states) is the first translational body; otherwise the first body.
"""
from dataclasses import dataclass
import functools
import math

from .block import TRANS, Body
from .errors import ModelError, ModelErrors


@dataclass
class Dof:
    index: int  # -1 for a fixed group (joined to ground)
    bodies: list  # body names
    ratios: dict  # body name -> ratio (theta_body = ratio * q)
    inertia: float  # reflected inertia sum ratio^2 J (kg m^2 or kg)
    kind: str

    @property
    def name(self):
        return self.bodies[0]


@dataclass
class SystemGraph:
    model: object
    dofs: list  # Dof (free ones first, index order), then fixed groups
    body_dof: dict  # body name -> Dof
    order: list  # names of blocks with kernels, in evaluation order
    movable: set = frozenset()  # bodies a switching block can move (movable_bodies)

    @property
    def free_dofs(self):
        return [d for d in self.dofs if d.index >= 0]

    @functools.cached_property
    def graph(self):
        """The bipartite graph of bodies and blocks (networkx, built when first asked
        for)."""
        return bipartite_graph(self.model)

    @functools.cached_property
    def _adjacent(self):
        """body -> the blocks connected to it (by a port, or reading its output)."""
        adjacent = {}
        for name, spec in self.model.blocks.items():
            for other in [*spec.connect.values(), *(b for b, _, _ in spec.inputs.values())]:
                if other != name and name not in adjacent.setdefault(other, []):
                    adjacent[other].append(name)
        return adjacent

    def neighbors(self, body):
        """The blocks connected to a body, in the file's order: the order of the graph's
        adjacency (for a body, not for a block)."""
        return self._adjacent.get(body, [])

    def to_dot(self):
        """Graphviz DOT of the system, laid out along the driveline: left to right from the
        body the excitation acts on (an engine or a source) to the far end; each coupling
        drawn from its body nearer the excitation to the other, one-port blocks (drags,
        sources) beside their body, signal wires dashed."""
        rank = self._driveline_rank()
        lines = ["digraph rattle {", "  rankdir=LR;", "  node [fontname=Helvetica];",
                 "  edge [fontname=Helvetica, fontsize=9, arrowhead=none];"]
        for d in self.dofs:
            label = "fixed" if d.index < 0 else f"DOF {d.index}"
            lines.append(f'  subgraph "cluster_{d.name}" {{ label="{label}";')
            for b in d.bodies:
                lines.append(f'    "{b}" [shape=ellipse];')
            lines.append("  }")
        for name, spec in self.model.blocks.items():
            if issubclass(spec.cls, Body):
                continue
            lines.append(f'  "{name}" [shape=box, label="{name}\\n{spec.cls.name}"];')
            ports = sorted(spec.connect.items(), key=lambda pb: rank.get(pb[1], 0))
            if len(ports) == 1:  # beside its body, not a step along the line
                port, body = ports[0]
                lines.append(f'  "{body}" -> "{name}" [label="{port}", constraint=false];')
            for k, (port, body) in enumerate(ports if len(ports) > 1 else []):
                edge = f'"{body}" -> "{name}"' if k == 0 else f'"{name}" -> "{body}"'
                lines.append(f'  {edge} [label="{port}"];')
            for key, (blk, out, _) in spec.inputs.items():
                lines.append(f'  "{blk}" -> "{name}" [style=dashed, constraint=false, '
                             f'arrowhead=normal, label="{out}->{key}"];')
        lines.append("}")
        return "\n".join(lines) + "\n"

    def _driveline_rank(self):
        """Each body's distance, in couplings, from the body the excitation drives."""
        blocks = self.model.blocks
        import networkx as nx

        g = nx.Graph()
        g.add_nodes_from(n for n, spec in blocks.items() if issubclass(spec.cls, Body))
        for spec in blocks.values():
            bodies = list(spec.connect.values())
            g.add_edges_from(zip(bodies, bodies[1:]))
        sources = [next(iter(spec.connect.values())) for spec in blocks.values()
                   if spec.cls.name in ("engine", "torque_source", "speed_source",
                                        "harmonic_torque") and spec.connect]
        root = sources[0] if sources else next(iter(g.nodes), None)
        if root is None:
            return {}
        rank = nx.single_source_shortest_path_length(g, root)
        far = max(rank.values(), default=0) + 1
        return {b: rank.get(b, far) for b in g.nodes}

    def describe(self):
        m = self.model
        lines = [f"model {m.name}: {len(m.bodies())} bodies, "
                 f"{sum(1 for s in m.blocks.values() if not issubclass(s.cls, Body))} blocks, "
                 f"{len(self.free_dofs)} degrees of freedom"]
        lines.append("degrees of freedom:")
        for d in self.dofs:
            unit = "kg m^2" if d.kind == "rotational" else "kg"
            tag = f"DOF {d.index:>2}" if d.index >= 0 else "fixed "
            parts = ", ".join(
                b if abs(d.ratios[b] - 1.0) < 1e-12 else f"{b} (x{d.ratios[b]:.6g})"
                for b in d.bodies)
            inert = f"{d.inertia:.6g} {unit}" if d.index >= 0 else "-"
            lines.append(f"  {tag}  {inert:>18}  {parts}")
        lines.append("couplings:")
        for name, spec in m.blocks.items():
            if issubclass(spec.cls, Body):
                continue
            conn = ", ".join(f"{p}={b}" for p, b in spec.connect.items())
            ins = ", ".join(f"{k}<-{b}.{o}" for k, (b, o, _) in spec.inputs.items())
            extra = f"  [{ins}]" if ins else ""
            lines.append(f"  {name:<16} {spec.cls.name:<16} {conn}{extra}")
        if self.order:
            lines.append("evaluation order: " + ", ".join(self.order))
        return "\n".join(lines) + "\n"


def is_switching(cls):
    """Is a block type a rigid constraint or a kernel depending on its values (a
    synchroniser: engaged or open)?"""
    from .block import Block

    base = Block.constraint_ratio.__func__
    return (cls.kernel is not None
            and getattr(cls.constraint_ratio, "__func__", None) is not base)


def switching_blocks(model):
    """Blocks that are a rigid constraint or a kernel depending on their values."""
    return [name for name, spec in model.blocks.items() if is_switching(spec.cls)]


def movable_bodies(model):
    """Bodies whose degree of freedom depends on the state of a switching block: every port
    body of such a block but its first (a synchroniser's gear joins its hub's DOF when
    engaged and has its own when open)."""
    out = set()
    for name in switching_blocks(model):
        spec = model.blocks[name]
        out.update(spec.connect[p.name] for p in spec.cls.ports[1:])
    return out


def build_graph(model):
    """Check the topology of a model and merge rigidly joined bodies into DOFs.

    The result is a pure function of the model's blocks (their types, connections, signal
    wiring and values) and of rattle's code: it is kept in the cache directory, so that a
    model run before is not analysed again, and networkx, whose import is 0.1-0.2 s of a
    warm run, is imported only when a graph is built."""
    from . import graphcache

    key = graphcache.key(model)
    found = graphcache.load(key, model)
    if found is not None:
        dofs, body_dof, order, movable = found
        return SystemGraph(model, dofs, body_dof, order, movable)
    errors = []
    _check_connected(model, errors)
    dofs, body_dof, constraints = _merge_bodies(model, errors)
    movable = movable_bodies(model)
    dofs = _number_dofs(model, dofs, movable, errors)
    order = _signal_order(model, constraints, errors)
    if errors:
        raise errors[0] if len(errors) == 1 else ModelErrors(errors)
    sg = SystemGraph(model, dofs, body_dof, order, frozenset(movable))
    graphcache.store(key, sg)
    return sg


def bipartite_graph(model):
    """The graph (networkx): a node per body and per other block, an edge per connected
    port and per signal wire."""
    import networkx as nx

    g = nx.Graph()
    bodies = model.bodies()
    for name, spec in bodies.items():
        g.add_node(name, kind="body", block=spec)
    for name, spec in model.blocks.items():
        if name in bodies:
            continue
        g.add_node(name, kind="block", block=spec)
        for port, body in spec.connect.items():
            g.add_edge(name, body, port=port)
        for key, (blk, out, _) in spec.inputs.items():
            g.add_edge(name, blk, signal=f"{out}->{key}")
    return g


def _check_connected(model, errors):
    """A subsystem not connected to the rest is an error."""
    import networkx as nx

    comps = list(nx.connected_components(bipartite_graph(model)))
    if len(comps) > 1:
        comps.sort(key=len, reverse=True)
        for comp in comps[1:]:
            names = sorted(comp)
            first = model.blocks[names[0]]
            errors.append(ModelError(
                f"disconnected subsystem: {', '.join(names)} is not connected to "
                f"{', '.join(sorted(comps[0])[:3])}...", model.file, first.line,
                f"blocks.{names[0]}"))


def _constraint_graph(model, errors):
    """The bodies joined by rigid constraints (networkx), and each constraint's ratio."""
    import networkx as nx

    bodies = model.bodies()
    cg = nx.Graph()
    cg.add_nodes_from(bodies)
    constraints = {}
    for name, spec in model.blocks.items():
        if name in bodies:
            continue
        r = spec.cls.constraint_ratio(spec.values)
        if r is not None:
            constraints[name] = r
            ports = [p.name for p in spec.cls.ports]
            a, b = spec.connect[ports[0]], spec.connect[ports[1]]
            if a == b:
                errors.append(ModelError("a constraint joins a body to itself", model.file,
                                         spec.line, f"blocks.{name}.connect"))
                continue
            if cg.has_edge(a, b):
                cg[a][b]["extra"].append(name)
            else:
                cg.add_edge(a, b, block=name, extra=[])
    return cg, constraints


def _merge_bodies(model, errors):
    """One DOF per group of rigidly joined bodies, with the bodies' ratios and the
    reflected inertia. Returns (dofs, body name -> Dof, constraint ratios)."""
    import networkx as nx

    cg, constraints = _constraint_graph(model, errors)
    bodies = model.bodies()
    dofs, body_dof = [], {}
    order = {n: i for i, n in enumerate(bodies)}
    for comp in nx.connected_components(cg):
        names = sorted(comp, key=order.__getitem__)  # file order (linear: no scan per group)
        # The reference body (ratio 1, the DOF's name, its kind) does not depend on the
        # order of the file where it matters: a group holding a translational body (a car
        # with its wheels merged through a rolling constraint) is translational, its
        # reference the first translational body; else the first body in file order.
        trans = [n for n in names if bodies[n].cls.kind == TRANS]
        if trans and trans[0] != names[0]:
            names.remove(trans[0])
            names.insert(0, trans[0])
        ratios = _ratios(model, cg, constraints, names[0], errors)
        fixed = any(bodies[n].cls.fixed for n in names)
        inertia = sum(ratios[n] ** 2 * bodies[n].cls.inertia(bodies[n].values) for n in names)
        if not fixed and not inertia > 0.0:
            spec = bodies[names[0]]
            errors.append(ModelError(
                f"body without inertia: {', '.join(names)} has total inertia 0; give it J > 0 "
                f"or join it rigidly to a body with inertia", model.file, spec.line,
                f"blocks.{names[0]}"))
        d = Dof(-1 if fixed else 0, names, ratios, inertia, bodies[names[0]].cls.kind)
        dofs.append(d)
        for n in names:
            body_dof[n] = d
    return dofs, body_dof, constraints


def _ratios(model, cg, constraints, first, errors):
    """theta_body / q of every body of a group, from its reference body through the
    constraints; a kinematic loop whose ratios disagree is an error."""
    ratios = {first: 1.0}
    stack = [first]
    while stack:
        a = stack.pop()
        for b in cg.neighbors(a):
            for blk in [cg[a][b]["block"], *cg[a][b]["extra"]]:
                spec = model.blocks[blk]
                r = constraints[blk]  # omega_b = r omega_a
                ports = [p.name for p in spec.cls.ports]
                src, dst = spec.connect[ports[0]], spec.connect[ports[1]]
                if (src, dst) != (a, b):
                    r = 1.0 / r
                want = ratios[a] * r
                if b in ratios:
                    if not math.isclose(ratios[b], want, rel_tol=1e-9):
                        errors.append(ModelError(
                            f"kinematic loop with inconsistent ratios: through {blk!r} body "
                            f"{b!r} would turn at {want:.6g} x the speed of {first!r}, "
                            f"through the rest of the loop at {ratios[b]:.6g} x", model.file,
                            spec.line, f"blocks.{blk}"))
                else:
                    ratios[b] = want
                    stack.append(b)
    return ratios


def _number_dofs(model, dofs, movable, errors):
    """DOF numbering: those holding a body that stays where it is whatever a switching
    block does (see movable_bodies) first, in file order; then the DOFs of movable bodies
    only. Engaging another synchroniser then leaves every number of the first kind alone.
    Returns the DOFs, free ones first (index order), then the fixed groups."""
    bodies = model.bodies()
    order_of = {n: i for i, n in enumerate(bodies)}

    def rank(d):
        fixed_part = [order_of[b] for b in d.bodies if b not in movable]
        return (0, min(fixed_part)) if fixed_part else (1, min(order_of[b] for b in d.bodies))

    free = sorted((d for d in dofs if d.index >= 0), key=rank)
    for i, d in enumerate(free):
        d.index = i
    if not free and bodies:  # a ground alone, or every body joined rigidly to one
        first = next(iter(bodies.values()))
        errors.append(ModelError(
            f"the model has no degree of freedom: every body ({', '.join(bodies)}) is fixed "
            f"or joined rigidly to a fixed one, so nothing moves; add a body that can turn "
            f"or slide", model.file, first.line, f"blocks.{first.name}"))
    return free + [d for d in dofs if d.index < 0]


def _signal_order(model, constraints, errors):
    """The blocks with kernels in evaluation order (signal wiring; the file order where
    free); a loop in the wiring is an error."""
    import networkx as nx

    sg = nx.DiGraph()
    kernels = [n for n, s in model.blocks.items()
               if s.cls.kernel is not None and n not in constraints]
    sg.add_nodes_from(kernels)
    for name in kernels:
        spec = model.blocks[name]
        for key, (blk, out, _) in spec.inputs.items():
            if blk in constraints:
                raise ModelError(f"{blk!r} acts as a rigid constraint here and has no outputs",
                                 model.file, spec.line, f"blocks.{name}.inputs.{key}")
            sg.add_edge(blk, name)
    try:
        cycle = nx.find_cycle(sg)
    except nx.NetworkXNoCycle:
        pos = {n: i for i, n in enumerate(kernels)}
        return list(nx.lexicographical_topological_sort(sg, key=lambda n: pos[n]))
    names = [e[0] for e in cycle]
    spec = model.blocks[names[0]]
    algebraic = all(model.blocks[n].cls.feedthrough for n in names)
    why = ("an algebraic loop: every block on it feeds its input straight through"
           if algebraic else "a signal loop: the blocks are evaluated once per step in "
           "signal order, so a loop cannot be ordered")
    errors.append(ModelError(
        "loop in the signal wiring: " + " -> ".join(names + [names[0]]) + f" ({why})",
        model.file, spec.line, f"blocks.{names[0]}.inputs"))
    return kernels

"""Linear modes of a model about an operating point (``rattle modes``).

Linearisation. The compiled right-hand side ``ydot = f(t, y)`` is differentiated by central
differences about the operating point y0 (by default the model's initial state: with
``initial.steady`` the kinematic steady motion; ``at`` sets the speed of that motion):

    A[:, i] = (f(y0 + h_i e_i) - f(y0 - h_i e_i)) / (2 h_i)

over the dynamic states only (positions, velocities, the blocks' internal states); the two
energy-ledger states are integrals, not dynamics, and are left out. The step of state i is

    h_i = sqrt(eps) * max(|y0_i|, scale_i)   (eps = 2.2e-16, sqrt(eps) = 1.5e-8)

with ``scale_i`` = 1e-3 rad (or m) for a position, 1 rad/s (or m/s) for a velocity and the
block's nominal scale (``State.scale``) for an internal state. For a linear model the
central difference has no truncation error and the Jacobian is exact to rounding; the
rounding error of column i is about eps |f| / h_i, so the floor of the scale is chosen
well above the static twists and speeds' rounding (1e-3 rad: a 100 N m preload on a
1e5 N m/rad shaft still gives 1e-8 relative), and well below any backlash gap (the step,
1.5e-11 rad, must not reach the next kink of a dead zone). The divisor is the step as
represented, (y0_i + h_i) - (y0_i - h_i).

Contacts (post/contacts.py). Before the Jacobian the operating point is put in a definite
contact state: every loaded gear_mesh closed on its drive flank (the driveline beyond it
turned kinematically), every idle gear either locked on the flank its drag presses it
against (``idle="locked"``, the default: every mesh closed) or free in the middle of its
gap (``idle="free"``: no mesh stiffness, one zero eigenvalue per idle gear). A model with
neither an engine block nor initial.steady keeps the contacts of its initial state.
Nonlinear elements are then linearised where they are: a backlash mesh in its gap has no
stiffness (only its gap damping), in contact its full stiffness k; exactly on a flank the
central difference straddles the kink and gives k / 2 (reported as "on a flank"). Friction
(sign of a relative speed) at zero relative speed is likewise straddled. The contact state
of every clearance element at the operating point is reported.

Eigen-analysis (numpy.linalg.eig of A). A complex pair lambda = -zeta w_n +- i w_d gives
f_d = |Im lambda| / 2 pi, f_n = |lambda| / 2 pi, zeta = -Re lambda / |lambda|. An eigenvalue
with |lambda| <= zero_tol * max |lambda| (default 1e-6) is a rigid-body mode (zero
frequency: a free-free chain has a double zero, a Jordan block, which eig splits by about
sqrt(eps |A|)); any other real eigenvalue an overdamped or first-order mode (listed with its
time constant -1 / lambda). Mode shape: the position part of the eigenvector (per DOF),
divided by its component of largest modulus (that component is 1). A mode in which no DOF
moves (its DOF part below INTERNAL_TOL = 1e-9 of its largest component: the pendulums of a
pendulum_absorber swinging against each other) is scaled by its largest internal state
instead, its shape is zero, its kinetic fractions NaN, and the table names the block whose
states carry it.

Energy fractions of a mode. Kinetic energy per DOF 1/2 J_i |lambda q_i|^2: fractions
J_i |q_i|^2 / sum_j J_j |q_j|^2. Strain energy per block, for every block: the quadratic part
of the energy it stores (the first entry of its energy ledger, e[0]) along the mode's
eigenvector phi (scaled as the shape; positions and internal states, the speeds left),
taken for its real and imaginary parts u (phi^H H phi = Re^T H Re + Im^T H Im) by

    S_k(u) = (E_k(y0 + a u) + E_k(y0 - a u) - 2 E_k(y0)) / (2 a^2) = 1/2 u^T H_k u

with a such that the largest component of a u is STRAIN_EPS = 1e-2 of its state's scale
(1e-5 rad for the positions' 1e-3 rad floor): small against the stage knees of dampers and
arc springs (degrees), large enough that blocks which evaluate their energy from a far
reference lose little to rounding (the clutch damper's coast side, from its outer knee:
3e-10 of the modal energy). A clearance element takes an a of its own that moves its X by
KINK_MARGIN = 0.1 of its distance from the kink (a closed mesh stays closed; the rounding
of X, about ulp(b/2), costs 2 ulp(X) depth / dX^2, 1e-10 at 1e-8 m of depth). For a
spring 1/2 k |theta_a - theta_b|^2 and a closed mesh 1/2 k |R_a theta_a - R_b theta_b|^2
result (to 1e-9 in the tests); 0 in a gap. Fractions are S_k over the sum of all blocks;
a block that stores nothing in any mode (sources, drags: e[0] = 0) is left out of
``strain_blocks``. A linear energy (gravity on a grade, m g sin(grade) x) has no quadratic
part but shows rounding, about ulp(E_k(y0)) / a^2.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from ..core.abi import array_functions
from ..core.codegen import compile_system
from ..core.errors import ModelError
from ..core.run import prepare
from ..core.system import initial_state, initial_work
from .contacts import place_contacts
from .evaluate import check_kernels as _check_kernels, rhs_at as _call

SQRT_EPS = math.sqrt(np.finfo(float).eps)
POSITION_SCALE = 1e-3  # rad or m
SPEED_SCALE = 1.0  # rad/s or m/s
ZERO_TOL = 1e-6
INTERNAL_TOL = 1e-9  # a mode whose DOF part is below this of its largest component
STRAIN_EPS = 1e-2  # strain perturbation: largest state change, in units of its scale
KINK_MARGIN = 0.1  # a clearance element's X moves by this part of its distance to its kink


@dataclass
class Modes:
    """The modal analysis of a model at one operating point (see the module docstring)."""

    model: object
    layout: object
    y0: np.ndarray  # operating point (all states, ledger included)
    A: np.ndarray  # Jacobian over the dynamic states
    state_names: list  # of the dynamic states
    steps: np.ndarray  # the difference step of each dynamic state
    eigenvalues: np.ndarray  # all, as eig returns them
    dof_names: list
    # oscillatory modes (one per complex pair, Im > 0), by increasing f_n
    lam: np.ndarray
    f_n: np.ndarray  # Hz
    f_d: np.ndarray  # Hz
    zeta: np.ndarray
    shapes: np.ndarray  # (mode, dof) complex, max |.| = 1
    kinetic: np.ndarray  # (mode, dof) fractions
    strain: np.ndarray  # (mode, block) fractions (nan where no strain energy)
    strain_blocks: list
    rigid: np.ndarray  # eigenvalues counted as zero
    real: np.ndarray  # other real eigenvalues (1/s)
    contacts: dict = field(default_factory=dict)  # clearance element -> description
    speed: tuple = None  # (body, omega rad/s) of the steady motion, if any
    vectors: np.ndarray = None  # (mode, dynamic state) eigenvectors, scaled as the shapes
    strain_energy: np.ndarray = None  # (mode, block) J, for the vectors as scaled
    placement: object = None  # contacts.Placement

    #: (mode) the block whose internal states carry a mode in which no DOF moves (the
    #: pendulums of an absorber swinging against each other), else None
    internal: list = None

    def dominant_dof(self, m):
        if self.internal and self.internal[m]:
            return "-"
        return self.dof_names[int(np.argmax(self.kinetic[m]))]

    def dominant_block(self, m):
        row = self.strain[m]
        if not self.strain_blocks or not np.any(np.isfinite(row)) or np.nansum(row) == 0:
            return "-"
        return self.strain_blocks[int(np.nanargmax(row))]


def operating_point(model, at=None):
    """Set the speed of the model's steady motion to ``at`` (rad/s); None leaves it."""
    if at is None:
        return
    steady = model.initial.get("steady")
    if not steady:
        raise ModelError("--at needs a model with initial.steady (the speed it sets is that "
                         "of the steady motion)", model.file, None, "initial.steady")
    body = steady[0]
    explicit = model.initial.get(body)
    if isinstance(explicit, dict) and "omega" in explicit:  # it would override the speed
        model.initial[body] = {k: v for k, v in explicit.items() if k != "omega"}
    model.initial["steady"] = (body, float(at))


def linear_model(model, engines=()):
    """The model as it is linearised: every ``gear_mesh``'s tooth-passing variation off
    (``stiffness_harmonics`` and ``te_amplitude`` zeroed: the mean k_m, no TE, so that the
    Jacobian does not see k(theta_a) at the operating angle), the orders of the
    ``engines`` (order excitations, block specs) at zero amplitude (``orders_off``) and the
    overrides that a block type's ``linearised_overrides(name, values)`` gives (an
    electric machine's ripple off); reloaded from the model's text with these overrides
    after its own, or the model itself when nothing changes."""
    from ..blocks.mesh import varies
    from ..core.model import load_model

    extra = []
    for name, spec in model.blocks.items():
        if spec.cls.name == "gear_mesh" and varies(spec.values):
            eps = spec.values.get("stiffness_harmonics") or ()
            if eps:
                extra.append(f"{name}.stiffness_harmonics=[{', '.join('0' for _ in eps)}]")
            extra.append(f"{name}.te_amplitude=0")
        hook = getattr(spec.cls, "linearised_overrides", None)  # a block's own excitation
        if hook is not None:
            extra += hook(name, spec.values)
    for spec in engines:  # the order excitations' overrides (Block.orders_off)
        extra += [f"{spec.name}.{k}={v}" for k, v in spec.cls.orders_off(spec.values).items()]
    if not extra:
        return model
    return load_model(path=model.file, text=model.text, filename=model.file,
                      overrides=list(model.overrides) + extra, max_samples=None)


def engine_blocks(model):
    """The order excitations of a model (specs: ``engine`` blocks, ``harmonic_torque`` by
    angle, any block that declares orders, core/block.py ``excitation_orders``): their
    pulsating torque, a function of the body's angle, is left out of the linear model, whose
    Jacobian would otherwise take its angle derivative at the one angle of the operating
    point as a stiffness (an engine's mean torque, a function of speed and throttle, stays)."""
    return [s for s in model.blocks.values() if s.cls.excitation_orders(s.values)]


def steps(lay, y0):
    """The central-difference step of each dynamic state (see the module docstring)."""
    n = lay.ledger
    scale = np.empty(n)
    scale[:lay.ndof] = POSITION_SCALE
    scale[lay.ndof:2 * lay.ndof] = SPEED_SCALE
    for kb in lay.kernels:
        for j, st in enumerate(kb.states):
            scale[kb.x_off + j] = st.scale if st.scale > 0 else 1.0
    return SQRT_EPS * np.maximum(np.abs(y0[:n]), scale)


def jacobian(lay, mod, y0, t=0.0):
    """(A, steps): d(ydot)/dy over the dynamic states by central differences."""
    n = lay.ledger
    h = steps(lay, y0)
    p = lay.p.copy()
    W0 = initial_work(lay)
    A = np.empty((n, n))
    yp = np.array(y0, dtype=float)
    dp = np.zeros(lay.n_states)
    dm = np.zeros(lay.n_states)
    for i in range(n):
        yi = y0[i]
        hi_p = (yi + h[i]) - yi
        yp[i] = yi + hi_p
        _call(lay, mod, t, yp, p, dp, W0)
        yp[i] = yi - hi_p
        _call(lay, mod, t, yp, p, dm, W0)
        yp[i] = yi
        A[:, i] = (dp[:n] - dm[:n]) / (2.0 * hi_p)
    return A, h


def clearance_X(lay, mod, t, y, W):
    """(X, H): each clearance element's spring coordinate and half gap at state y (W: the
    work vector of an rhs call at y)."""
    ncl = len(lay.clearances)
    X, V, H = (np.zeros(max(ncl, 1)) for _ in range(3))
    W = W.copy()
    array_functions(mod)[1](t, np.array(y, dtype=float), lay.p.copy(), W, lay.ix, X, V, H)
    _check_kernels(lay, W)
    return X[:ncl], H[:ncl]


def _on_flank_tol(x, half):
    return 1e-9 * max(half, abs(x), 1e-12)


def contact_states(lay, mod, y0, t=0.0):
    """{clearance element: 'closed (drive flank)' | 'closed (coast flank)' | 'open (gap)' |
    'on a flank' | 'closed (no backlash)'} at the operating point."""
    if not lay.clearances:
        return {}
    W = _call(lay, mod, t, np.array(y0, dtype=float), lay.p.copy(), np.zeros(lay.n_states),
              initial_work(lay))
    X, H = clearance_X(lay, mod, t, y0, W)
    out = {}
    for c, i in enumerate(lay.clearances):
        name = lay.kernels[i].name
        x, half = X[c], H[c]
        if half == 0.0:
            out[name] = "closed (no backlash)"
        elif abs(abs(x) - half) <= _on_flank_tol(x, half):
            out[name] = "on a flank (linearised at half its stiffness)"
        elif abs(x) > half:
            out[name] = "closed (drive flank)" if x > 0 else "closed (coast flank)"
        else:
            out[name] = "open (gap)"
    return out


def analyse(model, at=None, zero_tol=ZERO_TOL, t=None, idle="locked"):
    """The :class:`Modes` of ``model`` at its initial state (``at``: steady speed, rad/s),
    its contacts placed (post/contacts.py; ``idle``: 'locked' or 'free'), its meshes'
    tooth-passing variation and its engines' harmonics off (:func:`linear_model`)."""
    model = linear_model(model, engine_blocks(model))
    operating_point(model, at)
    lay, mod = prepare(model)
    compile_system(mod)
    if t is None:
        t = float(model.scenario.get("t_start", 0.0)) if hasattr(model, "scenario") else 0.0
    y0, placement = place_contacts(model, lay, mod, t, initial_state(lay), idle)
    A, h = jacobian(lay, mod, y0, t)
    contacts = contact_states(lay, mod, y0, t)
    return modes_of(model, lay, mod, y0, A, h, contacts, zero_tol, t, placement)


def modes_of(model, lay, mod, y0, A, h, contacts=None, zero_tol=ZERO_TOL, t=0.0,
             placement=None):
    ndof = lay.ndof
    lam, vec = np.linalg.eig(A) if A.size else (np.zeros(0, complex), np.zeros((0, 0)))
    big = float(np.max(np.abs(lam))) if lam.size else 0.0
    zero = np.abs(lam) <= zero_tol * big
    osc = (~zero) & (lam.imag > zero_tol * big)
    real = (~zero) & (np.abs(lam.imag) <= zero_tol * big)
    order = np.nonzero(osc)[0]
    order = order[np.argsort(np.abs(lam[order]))]
    L = lam[order]
    vectors = vec[:, order].T.copy()  # (mode, dynamic state)
    internal = [None] * len(order)
    for m in range(len(order)):
        j = int(np.argmax(np.abs(vectors[m, :ndof]))) if ndof else 0
        if vectors.shape[1] > 2 * ndof and (not ndof or np.abs(vectors[m, j])
                                             <= INTERNAL_TOL * np.max(np.abs(vectors[m]))):
            # no DOF moves: the mode lives in internal states; scale by the largest of them
            j = 2 * ndof + int(np.argmax(np.abs(vectors[m, 2 * ndof:])))
            internal[m] = _owner(lay, j)
        vectors[m] /= vectors[m, j]  # the shape's largest position component is 1
    shapes = vectors[:, :ndof].copy()
    J = np.array([d.inertia for d in lay.dofs])
    ke = J * np.abs(shapes) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        kinetic = ke / ke.sum(axis=1, keepdims=True) if len(order) else ke
    for m, owner in enumerate(internal):
        if owner:
            shapes[m] = 0.0
            kinetic[m] = np.nan
    names, energy = modal_strain(lay, mod, t, y0, vectors)
    steady = model.initial.get("steady")
    return Modes(
        model=model, layout=lay, y0=y0, A=A, state_names=lay.state_names[:lay.ledger],
        steps=h, eigenvalues=lam, dof_names=[d.name for d in lay.dofs], lam=L,
        f_n=np.abs(L) / (2 * np.pi), f_d=np.abs(L.imag) / (2 * np.pi),
        zeta=-L.real / np.abs(L), shapes=shapes, kinetic=kinetic,
        strain=strain_fractions(energy), strain_blocks=names, rigid=lam[zero],
        real=np.sort(lam[real].real), contacts=contacts or {},
        speed=tuple(steady) if steady else None, vectors=vectors, strain_energy=energy,
        placement=placement, internal=internal)


def _owner(lay, j):
    """The block whose internal state is dynamic state j."""
    for kb in lay.kernels:
        if kb.x_off <= j < kb.x_off + kb.x_len:
            return kb.name
    return "?"


def energy_scales(lay):
    """Scale of each dynamic state in the strain perturbation: the positions' floor
    (1e-3 rad or m), the blocks' nominal scales; 0 for the speeds, which are not moved."""
    s = np.zeros(lay.ledger)
    s[:lay.ndof] = POSITION_SCALE
    for kb in lay.kernels:
        for j, st in enumerate(kb.states):
            s[kb.x_off + j] = st.scale if st.scale > 0 else 1.0
    return s


def stored_energies(lay, mod, t, y, W0):
    """(e[0] of every block at state y (J), the work vector of that rhs call)."""
    W = _call(lay, mod, t, y, lay.p.copy(), np.zeros(lay.n_states), W0)
    offs = np.array([lay.w_E + kb.e_off for kb in lay.kernels], dtype=np.int64)
    return W[offs], W


def quadratic_energy(lay, mod, t, y0, v, eps=STRAIN_EPS):
    """1/2 v^T H_k v for every block k: the quadratic part of its stored energy E_k along the
    real pattern v of the dynamic states (speeds ignored), by the second difference
    (E_k(y0 + a v) + E_k(y0 - a v) - 2 E_k(y0)) / (2 a^2). a makes the largest component
    of a v eps of its state scale; a clearance element has an a of its own (see
    :func:`_clearance_amplitudes`)."""
    scale = energy_scales(lay)
    moved = scale > 0
    u = np.where(moved, v[:lay.ledger], 0.0)
    size = float(np.max(np.abs(u[moved]) / scale[moved])) if np.any(moved) else 0.0
    nk = len(lay.kernels)
    if size == 0.0:
        return np.zeros(nk)
    W0 = initial_work(lay)
    y = np.array(y0, dtype=float)
    E0, W = stored_energies(lay, mod, t, y, W0)
    amps = np.full(nk, eps / size)
    _clearance_amplitudes(lay, mod, t, y, W, u, eps / size, W0, amps)
    out = np.zeros(nk)
    d = np.zeros(lay.n_states)
    for a in np.unique(amps):
        d[:lay.ledger] = a * u
        Ep, _ = stored_energies(lay, mod, t, y + d, W0)
        Em, _ = stored_energies(lay, mod, t, y - d, W0)
        mine = amps == a
        out[mine] = ((Ep + Em - 2.0 * E0) / (2.0 * a * a))[mine]
    return out


def _clearance_amplitudes(lay, mod, t, y, W, u, a, W0, amps):
    """Set the amplitude of every clearance element with its kink off the operating point to
    move its X by KINK_MARGIN of its distance from the kink: it stays on its side (a closed
    mesh closed, an open one open), and as far as that allows, because its energy
    1/2 k (X - b/2)^2 loses about 2 ulp(X) (X - b/2) / dX^2 to the rounding of X. Left at
    ``a``: a mesh without backlash (no kink in its energy) and one exactly on a flank (the
    straddle gives half the stiffness, as the linearisation does)."""
    if not lay.clearances:
        return
    X0, H = clearance_X(lay, mod, t, y, W)
    d = np.zeros(lay.n_states)
    d[:lay.ledger] = a * u
    _, Wp = stored_energies(lay, mod, t, y + d, W0)
    Xp, _ = clearance_X(lay, mod, t, y + d, Wp)
    for c, k in enumerate(lay.clearances):
        x, half, dx = X0[c], H[c], abs(Xp[c] - X0[c])
        dist = abs(abs(x) - half)
        if half == 0.0 or dist <= _on_flank_tol(x, half) or dx == 0.0:
            continue
        amps[k] = a * KINK_MARGIN * dist / dx


def modal_strain(lay, mod, t, y0, vectors, eps=STRAIN_EPS):
    """(names, (mode, block) J): each mode's strain energy per block that stores any, the
    quadratic part along the real and the imaginary part of its eigenvector (for a complex
    pattern phi, phi^H H phi = Re^T H Re + Im^T H Im)."""
    nm = vectors.shape[0]
    E = np.zeros((nm, len(lay.kernels)))
    for m in range(nm):
        E[m] = (quadratic_energy(lay, mod, t, y0, vectors[m].real, eps)
                + quadratic_energy(lay, mod, t, y0, vectors[m].imag, eps))
    keep = [k for k in range(len(lay.kernels)) if np.any(E[:, k] != 0.0)]
    return [lay.kernels[k].name for k in keep], E[:, keep]


def strain_fractions(E):
    """Each block's share of a mode's strain energy (NaN for a mode that strains none)."""
    tot = E.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(tot != 0, E / np.where(tot != 0, tot, 1.0), np.nan)


def table(res):
    """The text table of ``rattle modes``."""
    lines = [f"model {res.model.name}: {len(res.dof_names)} degrees of freedom, "
             f"{len(res.state_names)} dynamic states"]
    if res.speed:
        lines.append(f"operating point: steady motion, {speed_text(res)}")
    else:
        lines.append("operating point: the model's initial state")
    if res.placement is not None and res.contacts:
        lines.append("contacts: " + res.placement.describe())
    if res.contacts:
        lines.append("clearance elements at the operating point:")
        for n, s in res.contacts.items():
            lines.append(f"  {n:<18} {s}")
    lines.append(f"{'mode':>4}  {'f_n Hz':>12}  {'f_d Hz':>12}  {'zeta':>10}  "
                 f"{'dominant DOF (kinetic)':<24}  dominant block (strain)")
    for m in range(len(res.lam)):
        db = res.dominant_block(m)
        if db != "-":
            db += f" ({res.strain[m, res.strain_blocks.index(db)]:.0%})"
        dd = res.dominant_dof(m)
        if dd == "-":
            dd = f"none ({res.internal[m]} only)"
        else:
            dd += f" ({res.kinetic[m, res.dof_names.index(dd)]:.0%})"
        lines.append(f"{m + 1:>4}  {res.f_n[m]:12.6g}  {res.f_d[m]:12.6g}  "
                     f"{res.zeta[m]:10.4g}  {dd:<24}  {db}")
    lines.append(f"rigid-body (zero) eigenvalues: {len(res.rigid)}")
    if len(res.real):
        lines.append("real (overdamped / first-order) eigenvalues, time constant:")
        for r in res.real:
            tau = -1.0 / r if r != 0 else math.inf
            lines.append(f"  {r:12.6g} 1/s  tau = {tau:.6g} s")
    lines.append(f"strain energy (every block's stored energy, quadratic part) in: "
                 f"{', '.join(res.strain_blocks) or 'no block'}")
    return "\n".join(lines)


def speed_text(res, short=False):
    """'flywheel at 209.44 rad/s (2000.0 rpm)', or 'car at 10 m/s (36.0 km/h)' for a
    translational steady body; ``short``: 'flywheel at 2000 rpm'."""
    b, w = res.speed
    if res.model.blocks[b].cls.kind == "rotational":
        si, user = f"{w:.6g} rad/s", f"{w * 30 / math.pi:.1f} rpm"
    else:
        si, user = f"{w:.6g} m/s", f"{w * 3.6:.1f} km/h"
    return f"{b} at {user}" if short else f"{b} at {si} ({user})"


def write_h5(res, path, group="modes"):
    """Write the modes to ``path`` (HDF5), group ``group``, with units attributes, on the
    dimensions ``mode`` (numbered from 1, as printed), ``dof``, ``block``, ``state`` and
    ``wrt_state`` (the Jacobian's columns), ``rigid_eigenvalue``, ``real_eigenvalue``."""
    from .h5out import axis, dataset as ds, group as h5group, names, numbered

    with h5group(path, group) as g:
        g.attrs["model"] = str(res.model.name)
        if res.placement is not None:
            g.attrs["idle"] = res.placement.idle
            g.attrs["contact_placement"] = res.placement.describe()
        if res.speed:
            g.attrs["steady_body"] = res.speed[0]
            g.attrs["steady_omega"] = res.speed[1]
            g.attrs["steady_omega_units"] = \
                "rad/s" if res.model.blocks[res.speed[0]].cls.kind == "rotational" else "m/s"
        numbered(g, "mode", len(res.f_n), "mode number, by increasing f_n")
        names(g, "dof", res.dof_names, "degree of freedom, in the order of the model's bodies")
        names(g, "block", res.strain_blocks, "block that stores strain energy")
        names(g, "state", res.state_names, "dynamic state")
        names(g, "wrt_state", res.state_names, "dynamic state (the Jacobian's columns)")
        axis(g, "rigid_eigenvalue", np.abs(res.rigid), "1/s",
             "|lambda| of the eigenvalues counted as zero (rigid-body modes)")
        axis(g, "real_eigenvalue", np.asarray(res.real), "1/s", "other real eigenvalues")
        mode = ("mode",)
        ds(g, "f_n", res.f_n, "Hz", "undamped natural frequency |lambda| / 2 pi", mode)
        ds(g, "f_d", res.f_d, "Hz", "damped natural frequency |Im lambda| / 2 pi", mode)
        ds(g, "zeta", res.zeta, "1", "damping ratio -Re lambda / |lambda|", mode)
        ds(g, "eigenvalue_real", res.lam.real, "1/s", "Re lambda of each mode", mode)
        ds(g, "eigenvalue_imag", res.lam.imag, "rad/s", "Im lambda of each mode", mode)
        ds(g, "shapes_real", res.shapes.real, "1",
           "mode shape (mode, dof): position part of the eigenvector, max |.| = 1",
           ("mode", "dof"))
        ds(g, "shapes_imag", res.shapes.imag, "1", "imaginary part of the mode shapes",
           ("mode", "dof"))
        ds(g, "kinetic_fraction", res.kinetic, "1", "kinetic energy fraction (mode, dof)",
           ("mode", "dof"))
        ds(g, "strain_fraction", res.strain, "1",
           "strain energy fraction (mode, block): each block's share of the mode's strain",
           ("mode", "block"))
        ds(g, "strain_energy", res.strain_energy, "J",
           "modal strain energy (mode, block): quadratic part of the block's stored energy "
           "for the eigenvector scaled as the shape", ("mode", "block"))
        ds(g, "jacobian", res.A, "1/s", "A = d(ydot)/dy over the dynamic states",
           ("state", "wrt_state"))
        c = g.create_group("contacts")
        for n, s in res.contacts.items():
            c.attrs[n] = s


PLOT_MODES = 8  # mode shapes drawn at most by rattle modes --plot (post/mode_select.py)


def shape_along(res, m):
    """The shape of mode m as real amplitudes per DOF (driveline order): each component's
    modulus with the sign of its phase relative to the largest one (a standing mode is
    real up to a common phase; damping makes it slightly complex)."""
    s = res.shapes[m]
    ref = s[int(np.argmax(np.abs(s)))]
    rel = s * np.conj(ref) / abs(ref)
    return np.abs(s) * np.where(rel.real >= 0.0, 1.0, -1.0)


def plot(res, path, modes=None, band=None, block=None, selection=None):
    """The mode shapes along the driveline (PNG, post/mode_plot.py) of the modes chosen by
    number, band (Hz) or dominant block (post/mode_select.py; by default those in which
    the gearbox takes part); ``selection``: (indices, caption) chosen beforehand."""
    from .mode_plot import draw
    from .mode_select import select

    if selection is None:
        selection = select(res, modes=modes, band=band, block=block, limit=PLOT_MODES)
    draw(res, path, *selection)

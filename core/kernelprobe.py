"""One kernel call on guarded arrays, and what it wrote or read outside its own entries
(the rule and where it is used: :mod:`rattle.core.kernelcheck`).

Every array argument is a buffer of its entries with :data:`PAD` guard entries on each
side; the kernel gets the entries. An argument's *own* entries are those the kernel may read
(for ``theta``, ``omega`` and ``tau`` its port bodies, for every other array all of them),
its *writable* entries those it may also write. Indices are the kernel's: ``n + k`` past the
end of an array of n entries, ``-n - k`` before its start (numba wraps a negative index
once, so index -1 is the last entry).
"""
from dataclasses import dataclass

import numpy as np

#: guard entries on each side of an array (a write further away is not seen)
PAD = 64
KERNEL_ARGS = ("theta", "omega", "ports", "p", "x", "dx", "u", "y", "tau", "e")
CLEARANCE_ARGS = ("theta", "omega", "ports", "p")
_BODY_ARRAYS = ("theta", "omega", "tau")
_WHAT = {"y": "its outputs", "dx": "its states' derivatives", "x": "its states",
         "u": "its signal inputs", "p": "its packed parameters", "ports": "its ports",
         "theta": "the bodies", "omega": "the bodies", "tau": "the bodies",
         "e": "stored energy, dissipated power, supplied power"}


def _nan_guards(n):
    """n NaNs with distinct payloads that no arithmetic produces (it makes 0x7ff8...0)."""
    return (np.arange(n, dtype=np.int64) + 0x7FF0_DEAD_0000_0001).view(np.float64)


@dataclass
class Arg:
    """An array argument: its entries, the ones the kernel may read and may write, and (for
    ``ports``) the index its guards hold: a port read past the end points at a guard of the
    body arrays."""

    name: str
    values: np.ndarray
    own: np.ndarray  # bool per entry
    write: np.ndarray  # bool per entry
    int_guard: int = 0

    def buffer(self, alt=()):
        """Guards, entries, guards; the buffer positions ``alt`` hold other values (finite
        and distinct for floats, body 0 for ports)."""
        n = self.values.size
        if self.values.dtype == np.int64:
            buf = np.full(n + 2 * PAD, self.int_guard, dtype=np.int64)
            buf[PAD:PAD + n] = self.values
            buf[np.asarray(alt, dtype=np.int64)] = 0
            return buf
        buf = _nan_guards(n + 2 * PAD)
        buf[PAD:PAD + n] = self.values
        alt = np.asarray(alt, dtype=np.int64)
        buf[alt] = 1000.5 + alt
        return buf

    def outside(self):
        """Buffer positions of the entries the kernel does not own (guards included)."""
        pad = np.zeros(PAD, bool)
        return np.flatnonzero(~np.concatenate([pad, self.own, pad]))

    def stray_writes(self, before, after):
        """Indices (the kernel's) of the entries changed that it may not write."""
        pad = np.zeros(PAD, bool)
        allowed = np.concatenate([pad, self.write, pad])
        changed = before.view(np.int64) != after.view(np.int64)
        return [self.index(pos) for pos in np.flatnonzero(changed & ~allowed)]

    def index(self, pos):
        """The kernel's index of a buffer position."""
        i = int(pos) - PAD
        return i - self.values.size if i < 0 else i


def _call(disp, t, args, bufs, attr):
    """Call the kernel on the entries of the buffers; the result's fingerprint: its return
    value and its writable entries, bitwise (``raised`` if it raised)."""
    views = [b[PAD:PAD + a.values.size] for a, b in zip(args, bufs)]
    try:
        out = disp(*views) if attr == "clearance_kernel" else disp(t, *views)
    except Exception:
        return "raised"
    ret = np.asarray(out if out is not None else (), dtype=np.float64).tobytes()
    return ret + b"".join(v[a.write].tobytes() for a, v in zip(args, views))


def probe(disp, t, args, attr):
    """[(verb, array name, index)] of the stray writes and the reads outside its own
    entries of one call of ``disp`` (index None: a read that no single entry explains);
    None if the kernel raised at this state (no verdict: the run names a kernel that
    raises)."""
    bufs = [a.buffer() for a in args]
    before = [b.copy() for b in bufs]
    ref = _call(disp, t, args, bufs, attr)
    if ref == "raised":
        return None
    found = [("writes", a.name, i) for a, b0, b in zip(args, before, bufs)
             for i in a.stray_writes(b0, b)]
    for k, a in enumerate(args):
        outside = a.outside()
        if outside.size == 0 or _alt_call(disp, t, args, k, outside, attr) == ref:
            continue
        cells = [a.index(pos) for pos in outside
                 if _alt_call(disp, t, args, k, [pos], attr) != ref]
        found += [("reads", a.name, i) for i in cells] or [("reads", a.name, None)]
    return found


def _alt_call(disp, t, args, k, positions, attr):
    """The fingerprint of a call whose argument k has other values at ``positions``."""
    bufs = [a.buffer(positions if j == k else ()) for j, a in enumerate(args)]
    return _call(disp, t, args, bufs, attr)


def trial_arrays(lay, kb, attr, start, dt, rel, seed):
    """(t, [Arg]) of a kernel block at a trial state: the system's initial state ``start``
    (state vector, work vector) at t_start + dt, every body's position and speed, the
    block's states and inputs perturbed by ``rel`` (1 + |value|) standard normal draws."""
    s, W = start
    rng = np.random.default_rng(seed)

    def perturbed(v):
        v = np.array(v, dtype=np.float64)
        return v + rel * (1.0 + np.abs(v)) * rng.standard_normal(v.size)

    nd = lay.ndof
    ratio = np.asarray(lay.body_ratio, dtype=np.float64)
    dof = np.asarray(lay.body_dof, dtype=np.int64)
    free = dof >= 0
    theta = np.where(free, ratio * s[np.where(free, dof, 0)], 0.0)
    omega = np.where(free, ratio * s[nd + np.where(free, dof, 0)], 0.0)
    nb = theta.size
    at_ports = np.zeros(nb, bool)
    at_ports[kb.ports] = True
    yes = lambda n: np.ones(n, bool)  # noqa: E731
    no = lambda n: np.zeros(n, bool)  # noqa: E731
    ports = Arg("ports", np.asarray(kb.ports, dtype=np.int64), yes(len(kb.ports)),
                no(len(kb.ports)), int_guard=nb)
    head = [Arg("theta", perturbed(theta), at_ports, no(nb)),
            Arg("omega", perturbed(omega), at_ports, no(nb)), ports,
            Arg("p", lay.p[kb.p_off:kb.p_off + kb.p_len].copy(), yes(kb.p_len), no(kb.p_len))]
    t = float(lay.model.scenario.get("t_start", 0.0)) + dt
    if attr == "clearance_kernel":
        return t, head
    u0 = W[lay.w_U + kb.u_off:lay.w_U + kb.u_off + kb.u_len]
    n_x, n_y = kb.x_len, kb.y_len
    return t, head + [
        Arg("x", perturbed(s[kb.x_off:kb.x_off + n_x]), yes(n_x), no(n_x)),
        Arg("dx", np.zeros(n_x), yes(n_x), yes(n_x)),
        Arg("u", perturbed(u0), yes(kb.u_len), no(kb.u_len)),
        Arg("y", np.zeros(n_y), yes(n_y), yes(n_y)),
        Arg("tau", perturbed(np.zeros(nb)), at_ports, at_ports.copy()),
        Arg("e", np.zeros(3), yes(3), yes(3))]


def describe(lay, kb, verb, name, i):
    """One line naming what the kernel wrote or read: the array, the index, why not."""
    n = {"theta": len(lay.bodies), "omega": len(lay.bodies), "tau": len(lay.bodies),
         "ports": len(kb.ports), "p": kb.p_len, "x": kb.x_len, "dx": kb.x_len,
         "u": kb.u_len, "y": kb.y_len, "e": 3}[name]
    named = {"y": kb.spec.cls.outputs, "u": kb.spec.cls.inputs}.get(name)
    names = f": {', '.join(o.name for o in named)}" if named else ""
    what = f"{name} has {n} entr{'y' if n == 1 else 'ies'} ({_WHAT[name]}{names})"
    if i is None:
        return f"{verb} {name} outside its entries ({what})"
    if i < 0:
        return f"{verb} {name}[{i}], before {name}[0]: {what}"
    if i >= n:
        return f"{verb} {name}[{i}], past the end: {what}"
    if name in _BODY_ARRAYS and i not in kb.ports:
        ports = ", ".join(repr(lay.bodies[b]) for b in kb.ports) or "none"
        return (f"{verb} {name}[{i}], of body {lay.bodies[i]!r}, which is not at one of its "
                f"ports (its port bodies: {ports})")
    return f"{verb} {name}[{i}], which it may only read"

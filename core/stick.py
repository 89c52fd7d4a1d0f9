"""The stick solve of ideal Coulomb clutches (blocks with ``stick_constraint``): the torques of
the clutches that stick, found jointly for every group of bodies they hold together.

A clutch sticks (Karnopp's law) while its slip |w| = |omega_a - omega_b| is below its
stick band v_stick, it is clamped, and the torque it must carry to hold its bodies together
is within its static capacity T_s. A sticking clutch carries that constraint torque exactly:
the bodies (DOFs) it joins, with every other sticking clutch's, move as one body, and each
clutch's torque is what balances the part on its side (a tree: the leaves' torques first).
A clamped clutch in the band whose torque would exceed its capacity slides at its kinetic
level, with the sign of the torque it would have to carry (the most overloaded first, then
the rest solved again); outside the band it slides at T_k sign(w). So inside the band the
slip stays constant (at most v_stick) and the stuck bodies accelerate exactly alike.

The solve runs in the right-hand side after every block's kernel (codegen): each clutch's
kernel has written its slip, capacity, kinetic level, clamp state and whether it is in the
band into its outputs; the solve adds every clutch torque to ``tau`` and completes the
outputs and the energy entries (dissipated power T w; exact, so the ledger closes, and
within the band it may be below zero by at most T_s v_stick).

Table (a tuple of int literals, 3 per clutch): the position in the index table of the
clutch's two ports, the W index of its outputs, the W index of its energy entries. A
clutch that closes a loop of sticking clutches carries no torque (the loop's split is
indeterminate); a clutch to a fixed body holds its group at rest.
"""
import math

from .jit import jit

# the outputs every stick_constraint block writes (its kernel) and completes (this solve)
Y_TORQUE, Y_SLIP, Y_LOCKED, Y_CAPACITY, Y_KINETIC, Y_NORMAL, Y_POWER, Y_BAND = range(8)


def scratch_size(ndof, nstick):
    """W entries the solve works in: 8 per node (the DOFs and the ground), 3 per clutch."""
    return 8 * (ndof + 1) + 3 * nstick


@jit
def stick_solve(tau, p, ix, W, table, nb, nd, p_mass, bdof_at, w_scr):
    """Add the torques of the stick_constraint blocks of ``table`` to tau (see above)."""
    n = len(table) // 3
    nn = nd + 1  # nodes: the DOFs, then the ground (fixed bodies)
    sfac = W[w_scr + nn:w_scr + 2 * nn]
    Q = W[w_scr + 2 * nn:w_scr + 3 * nn]
    need = W[w_scr + 3 * nn:w_scr + 4 * nn]
    order = W[w_scr + 4 * nn:w_scr + 5 * nn]
    seen = W[w_scr + 5 * nn:w_scr + 6 * nn]
    up = W[w_scr + 6 * nn:w_scr + 7 * nn]  # the clutch to the parent node, -1 at a root
    acc = W[w_scr + 7 * nn:w_scr + 8 * nn]
    c0 = w_scr + 8 * nn
    state = W[c0:c0 + n]  # 1 sticking, 0 sliding
    T = W[c0 + n:c0 + 2 * n]
    sgn = W[c0 + 2 * n:c0 + 3 * n]  # direction of a breakaway in the band
    for c in range(n):
        y = table[3 * c + 1]
        state[c] = 1.0 if W[y + Y_BAND] > 0.5 else 0.0
        sgn[c] = 0.0
    for _ in range(n + 1):
        # generalised forces of the DOFs with every sliding clutch's torque
        for d in range(nn):
            Q[d] = 0.0
        for i in range(nb):
            r = p[i]
            if r != 0.0:
                Q[int(ix[bdof_at + i])] += r * tau[i]
        for c in range(n):
            if state[c] > 0.5:
                continue
            y = table[3 * c + 1]
            w = W[y + Y_SLIP]
            s = sgn[c] if sgn[c] != 0.0 else (1.0 if w > 0.0 else (-1.0 if w < 0.0 else 0.0))
            T[c] = W[y + Y_KINETIC] * s
            a = int(ix[table[3 * c]])
            b = int(ix[table[3 * c] + 1])
            if p[a] != 0.0:
                Q[int(ix[bdof_at + a])] -= p[a] * T[c]
            if p[b] != 0.0:
                Q[int(ix[bdof_at + b])] += p[b] * T[c]
        _solve_groups(p, ix, table, state, T, sfac, Q, need, order, seen, up, acc, nd,
                      p_mass, bdof_at)
        worst = -1
        excess = 1.0 + 1e-12
        for c in range(n):
            if state[c] > 0.5:
                cap = W[table[3 * c + 1] + Y_CAPACITY]
                if abs(T[c]) > excess * cap:
                    excess = abs(T[c]) / cap if cap > 0.0 else math.inf
                    worst = c
        if worst < 0:
            break
        state[worst] = 0.0
        sgn[worst] = 1.0 if T[worst] > 0.0 else -1.0
    for c in range(n):
        a = int(ix[table[3 * c]])
        b = int(ix[table[3 * c] + 1])
        y = table[3 * c + 1]
        tau[a] -= T[c]
        tau[b] += T[c]
        W[y + Y_TORQUE] = T[c]
        W[y + Y_LOCKED] = state[c]
        P = T[c] * W[y + Y_SLIP]
        W[y + Y_POWER] = P
        e = table[3 * c + 2]
        W[e] = 0.0
        W[e + 1] = P
        W[e + 2] = 0.0


@jit
def _node(p, ix, body, nd, bdof_at):
    return nd if p[body] == 0.0 else int(ix[bdof_at + body])


@jit
def _solve_groups(p, ix, table, state, T, sfac, Q, need, order, seen, up, acc, nd,
                  p_mass, bdof_at):
    """The torques T of the sticking clutches: each group of nodes joined by them moves
    as one (at rest when it holds the ground); a breadth-first tree from the group's root,
    then the torques from the leaves in."""
    n = len(table) // 3
    nn = nd + 1
    for d in range(nn):
        seen[d] = 0.0
        up[d] = -1.0
    for c in range(n):
        if state[c] > 0.5:
            T[c] = 0.0
    for start in range(nn - 1, -1, -1):  # the ground first: a group that holds it is at rest
        if seen[start] > 0.5:
            continue
        # breadth-first over the sticking clutches from start
        seen[start] = 1.0
        sfac[start] = 1.0
        order[0] = start
        head, tail = 0, 1
        while head < tail:
            d = int(order[head])
            head += 1
            for c in range(n):
                if state[c] < 0.5:
                    continue
                a = int(ix[table[3 * c]])
                b = int(ix[table[3 * c] + 1])
                na = _node(p, ix, a, nd, bdof_at)
                nb_ = _node(p, ix, b, nd, bdof_at)
                if na == d and seen[nb_] < 0.5:
                    other, ra, rb = nb_, p[a], p[b]  # omega_a = omega_b: r_a v_d = r_b v_o
                elif nb_ == d and seen[na] < 0.5:
                    other, ra, rb = na, p[b], p[a]
                else:
                    continue
                seen[other] = 1.0
                up[other] = c
                sfac[other] = sfac[d] * ra / rb if rb != 0.0 else 0.0
                order[tail] = other
                tail += 1
        # the group's common acceleration (none with the ground in it)
        if start == nd:
            u = 0.0
        else:
            num = 0.0
            den = 0.0
            for k in range(tail):
                d = int(order[k])
                num += sfac[d] * Q[d]
                den += sfac[d] * sfac[d] * p[p_mass + d]
            u = num / den
        for k in range(tail):
            d = int(order[k])
            acc[d] = sfac[d] * u
            need[d] = (p[p_mass + d] * acc[d] - Q[d]) if d != nd else 0.0
        for k in range(tail - 1, 0, -1):  # leaves first: the clutch to the parent node
            d = int(order[k])
            c = int(up[d])
            a = int(ix[table[3 * c]])
            b = int(ix[table[3 * c] + 1])
            if _node(p, ix, b, nd, bdof_at) == d:  # d on side b: it gets +r_b T
                T[c] = need[d] / p[b]
                parent = _node(p, ix, a, nd, bdof_at)
                need[parent] += p[a] * T[c]
            else:  # d on side a: it gets -r_a T
                T[c] = -need[d] / p[a]
                parent = _node(p, ix, b, nd, bdof_at)
                need[parent] -= p[b] * T[c]

"""Contact records of the clearance elements, and which of their entries are impacts.

The loop (``solvers/loop.py``) records every contact of every clearance element (a gear
mesh, a backlash): entry time and relative velocity Xdot, exit time and Xdot, the peak
contact force, the flank. An entry is an *impact* when the kinetic energy of the relative
motion it stops reaches a threshold E_min (``solver.impact_energy``, default 1e-7 J):

    impact  <=>  1/2 m_eq Xdot_in^2 >= E_min,    m_eq = 1 / (R_a^2 / J_a + R_b^2 / J_b)

(m_eq in kg m^2 and Xdot in rad/s for a backlash block: the energy is the same quantity).
The entries below it are the micro re-contacts of a gear that rests on, or creeps along, a
flank; docs/physics.md section 11.1 gives the measurement that chose the default. A record
whose entry velocity is NaN is a contact already closed when the run started; one whose exit
time is NaN was still closed when it ended. Neither is an entry.
"""
import numpy as np

#: the columns of a contact record, in the loop's order (loop.EV_*), and their meaning
COLUMNS = ("time", "velocity", "exit_time", "exit_velocity", "peak_force", "flank")


def entry_energy(velocity, m_eq):
    """1/2 m_eq Xdot^2 of each entry (J); NaN where the record has no entry."""
    v = np.asarray(velocity, dtype=float)
    return 0.5 * m_eq * v * v


def is_entry(velocity):
    """The records that begin with an entry into contact (not a contact open at the start)."""
    return np.isfinite(np.asarray(velocity, dtype=float))


def is_impact(velocity, m_eq, e_min):
    """The records whose entry is an impact: 1/2 m_eq Xdot_in^2 >= e_min (every entry when
    e_min <= 0, whatever m_eq: the files of rattle before contact records held impacts)."""
    if e_min <= 0.0:
        return is_entry(velocity)
    with np.errstate(invalid="ignore"):
        return is_entry(velocity) & (entry_energy(velocity, m_eq) >= e_min)


def counts(records, m_eq, e_min):
    """{entries_drive, entries_coast, impacts_drive, impacts_coast} of one element's
    records (a dict with ``velocity`` and ``flank`` arrays)."""
    v, flank = records["velocity"], np.asarray(records["flank"])
    entry, impact = is_entry(v), is_impact(v, m_eq, e_min)
    return {"entries_drive": int(np.sum(entry & (flank > 0))),
            "entries_coast": int(np.sum(entry & (flank < 0))),
            "impacts_drive": int(np.sum(impact & (flank > 0))),
            "impacts_coast": int(np.sum(impact & (flank < 0)))}


def entries(records):
    """The records (a dict of arrays, as in ``result.events[PAIR]``) that begin with an entry
    into contact: the same dict with every array column filtered."""
    keep = is_entry(records["velocity"])
    return {k: (v[keep] if np.ndim(v) == 1 and len(v) == keep.size else v)
            for k, v in records.items()}

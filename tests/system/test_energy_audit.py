"""Whole-driveline energy audit: work in = kinetic + stored + dissipated, over every block.

Engine with firing harmonics, multi-stage clutch damper with a sticking friction state,
elastic shafts, a loaded mesh and an idle gear on a backlash mesh with bearing, oil-shear and
churning drag from one oil, an open synchroniser, half shaft, a distributed LuGre tire with
rolling resistance and a vehicle with aerodynamic drag on a grade. The tire load is held
constant here (a load that changes in time changes the bristles' stored energy without
mechanical work).
"""
import numpy as np
import pytest

from conftest import run_text

MODEL = """
rattle: 1
name: audit
blocks:
  flywheel: {type: inertia, J: 0.12}
  engine:
    type: engine
    connect: {flange: flywheel}
    torque: 60
    orders: [2, 4]
    amplitudes: [80, 25]
  hub: {type: inertia, J: 2.5e-3}
  clutch:
    type: clutch_damper
    connect: {a: flywheel, b: hub}
    drive_stages: [[2.5 deg, 15, 0.5], [11 deg, 950, 7.5]]
    k_stop: 2.0e4
    hysteresis: elastoplastic
  pinion: {type: inertia, J: 5.0e-4}
  shaft: {type: spring_damper, k: 3.0e4, c: 1.0, connect: {a: hub, b: pinion}}
  wheel_gear: {type: inertia, J: 3.0e-3}
  mesh1: {type: gear_mesh, connect: {a: pinion, b: wheel_gear}, base_radius_a: 15 mm,
          base_radius_b: 50 mm, k: 3e8, c: 1800, backlash: 0.08 mm}
  idler: {type: inertia, J: 6.5e-4}
  hubring: {type: inertia, J: 1.0e-3}
  rattle: {type: gear_mesh, connect: {a: pinion, b: idler}, base_radius_a: 22 mm,
           base_radius_b: 43 mm, k: 3e8, c: 1000, backlash: 0.09 mm}
  shaft_o: {type: spring_damper, k: 4.0e4, c: 1.0, connect: {a: wheel_gear, b: hubring}}
  sync: {type: synchronizer, connect: {hub: hubring, gear: idler}, engaged: "no", c_open: 2e-4}
  oil: {type: oil, nu_40: 100 cSt, nu_100: 15 cSt, inputs: {temperature: 80 degC}}
  housing: {type: ground}
  bearing: {type: bearing_drag, connect: {gear: idler, shaft: hubring}, f0: 3, d_m: 42 mm,
            inputs: {nu: oil.nu}}
  film: {type: oil_shear_drag, connect: {gear: idler, other: hubring}, L: 18 mm, R: 21 mm,
         j: 50 um, inputs: {eta: oil.eta}}
  churn: {type: churning_drag, connect: {gear: idler, housing: housing}, R: 46 mm, B: 18 mm,
          Z: 37, h_t: 5.6 mm, h: 20 mm, V0: 1.8e-3, inputs: {nu: oil.nu, rho: oil.rho}}
  wheels: {type: inertia, J: 2.4}
  halfshaft: {type: spring_damper, k: 1.2e4, c: 40, connect: {a: hubring, b: wheels}}
  car: {type: mass, m: 1250}
  body: {type: vehicle, connect: {body: car}, L_a: 1.05, L_b: 1.55, grade: 0.03}
  tire: {type: lugre_tire, connect: {wheel: wheels, vehicle: car}, model: distributed, N: 6,
         r: 0.3, sigma0: 181.54, sigma1: 1.0, mu_c: 0.8, mu_s: 1.55, v_s: 6.57, L: 0.18,
         inputs: {normal_load: 7300}}
initial: {steady: {body: flywheel, omega: 1500 rpm}}
scenario: {t_end: 0.3, sample_rate: 2000}
solver: {rtol: 1e-8}
"""


def test_whole_driveline_energy_audit():
    res = run_text(MODEL)
    s = res.signals
    work = s["system.work_in"]
    balance = (s["system.kinetic_energy"] + s["system.stored_energy"] + s["system.dissipated"]
               - work)
    scale = np.max(np.abs(work))
    assert scale > 100.0  # the engine really did work
    drift = np.max(np.abs(balance - balance[0])) / scale
    assert drift < 1e-6, drift
    # every dissipating element took its share and none of them drove the system
    assert s["system.dissipated"][-1] > 0.0
    assert np.all(np.diff(s["system.dissipated"]) >= -1e-12 * scale)
    assert len(res.events["rattle"]["time"]) > 0  # the idle gear rattled meanwhile
    assert res.flags == []  # the run's own ledger check (core/plausible.py) agrees

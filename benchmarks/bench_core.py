"""Benchmark of the compiled loop (issue: core framework).

A chain of 12 bodies (flywheel, hub, two input-shaft bodies, two output-shaft bodies, ring
gear, wheel) with 2 loaded meshes and 4 idle gears on backlash meshes with drag, 3 s
simulated at rtol 1e-6, driven by a 2nd-order pulsating torque. It compares, in one run:

- rattle's compiled loop (``simulate``; median of several runs, compile excluded);
- a monolithic hand-written numba DOPRI5 of the same equations (``monolithic.py``);
- ``scipy.integrate.solve_ivp`` (RK45) on the same equations with the monolithic numba RHS,
  the same per-state absolute tolerances and the same step cap;
- the compile/cache phase of a second ``rattle run`` of the same topology in a fresh process.

Run: ``python benchmarks/bench_core.py [--t-end 3] [--repeat 3]``
"""
import argparse
import math
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

F_FIRE = 50.0  # Hz, 2nd order at 1500 rpm
T_MEAN, T_AMP = 60.0, 90.0


def model_text(t_end):
    n = int(t_end * F_FIRE * 8) + 8
    rows = ", ".join(f"[{k / (8 * F_FIRE):.6g}, {T_MEAN + T_AMP * math.sin(2 * math.pi * k / 8):.6g}]"
                     for k in range(n + 1))
    return textwrap.dedent(f"""\
    rattle: 1
    name: bench_chain
    blocks:
      flywheel: {{type: inertia, J: 0.12}}
      hub: {{type: inertia, J: 3.0e-3}}
      in1: {{type: inertia, J: 1.5e-3}}
      in2: {{type: inertia, J: 1.5e-3}}
      out1: {{type: inertia, J: 4.0e-3}}
      out2: {{type: inertia, J: 4.0e-3}}
      ring: {{type: inertia, J: 2.0e-2}}
      wheel: {{type: inertia, J: 90.0}}
      g2: {{type: inertia, J: 6.5e-4}}
      p3: {{type: inertia, J: 2.0e-4}}
      p4: {{type: inertia, J: 1.6e-4}}
      p5: {{type: inertia, J: 1.4e-4}}
      engine: {{type: torque_source, mode: time_table, connect: {{flange: flywheel}}, table: [{rows}]}}
      clutch: {{type: spring_damper, k: 700, c: 2.0, connect: {{a: flywheel, b: hub}}}}
      shaft_h: {{type: spring_damper, k: 3.0e4, c: 1.0, connect: {{a: hub, b: in1}}}}
      shaft_i: {{type: spring_damper, k: 5.0e4, c: 1.0, connect: {{a: in1, b: in2}}}}
      shaft_o: {{type: spring_damper, k: 5.0e4, c: 1.0, connect: {{a: out1, b: out2}}}}
      halfshaft: {{type: spring_damper, k: 1.2e4, c: 30.0, connect: {{a: ring, b: wheel}}}}
      mesh1: {{type: gear_mesh, connect: {{a: in2, b: out1}}, base_radius_a: 0.015, base_radius_b: 0.05,
              k: 3.0e8, c: 2000, backlash: 0.08 mm}}
      final: {{type: gear_mesh, connect: {{a: out2, b: ring}}, base_radius_a: 0.02, base_radius_b: 0.07,
              k: 5.0e8, c: 3000, backlash: 0.1 mm}}
      m2: {{type: gear_mesh, connect: {{a: in1, b: g2}}, base_radius_a: 0.022, base_radius_b: 0.045,
           k: 2.0e8, c: 600, backlash: 0.1 mm}}
      m3: {{type: gear_mesh, connect: {{a: out1, b: p3}}, base_radius_a: 0.04, base_radius_b: 0.03,
           k: 2.0e8, c: 500, backlash: 0.1 mm}}
      m4: {{type: gear_mesh, connect: {{a: out1, b: p4}}, base_radius_a: 0.035, base_radius_b: 0.034,
           k: 2.0e8, c: 450, backlash: 0.1 mm}}
      m5: {{type: gear_mesh, connect: {{a: out2, b: p5}}, base_radius_a: 0.031, base_radius_b: 0.038,
           k: 2.0e8, c: 450, backlash: 0.1 mm}}
      d2: {{type: torque_source, torque: -0.08, connect: {{flange: g2}}}}
      d3: {{type: torque_source, torque: -0.04, connect: {{flange: p3}}}}
      d4: {{type: torque_source, torque: -0.04, connect: {{flange: p4}}}}
      d5: {{type: torque_source, torque: -0.04, connect: {{flange: p5}}}}
      load: {{type: torque_source, torque: -180, connect: {{flange: wheel}}}}
    initial: {{steady: {{body: flywheel, omega: 1500 rpm}}}}
    scenario: {{t_end: {t_end}, sample_rate: 2 kHz}}
    solver: {{rtol: 1e-6}}
    """)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--t-end", type=float, default=3.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-scipy", action="store_true")
    args = ap.parse_args()
    from scipy.integrate import solve_ivp

    from rattle.core.model import load_model
    from rattle.core.run import prepare, simulate
    from rattle.core.system import initial_state, max_step, tolerances

    text = model_text(args.t_end)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "bench_chain.yaml")
        with open(path, "w") as fh:
            fh.write(text)
        model = load_model(path)
        first = simulate(model)
        print(f"first run: compile/cache {first.stats['compile_time']:.2f} s "
              f"({first.stats['cache']}), solve {first.stats['solve_time']:.3f} s")
        lay, _ = prepare(model)
        y0 = initial_state(lay)
        atol, rel = tolerances(lay, model.solver)
        hmax, _ = max_step(lay, model.solver)
        import monolithic as mono

        arr = mono.build(lay)
        args_m = (arr["springs"], arr["meshes"], arr["consts"], arr["tab"], arr["eng"],
                  arr["ratio"], arr["dof"], arr["invm"], arr["nd"], arr["nb"])
        mono.dopri5(y0.copy(), 0.0, 1e-4, 1e-6, hmax, 1e-6, atol, rel, *args_m)  # compile
        solves, mono_times = [], []
        for _ in range(args.repeat):  # alternating: the shared machine's speed drifts
            r = simulate(model)
            solves.append(r.stats["solve_time"])
            y = y0.copy()
            t0 = time.perf_counter()
            steps, rej, nfev = mono.dopri5(y, 0.0, args.t_end, 1e-6, hmax, 1e-6, atol, rel,
                                           *args_m)
            mono_times.append(time.perf_counter() - t0)
        st = r.stats
        print(f"rattle: {st['steps']} steps, {st['rejected']} rejected, {st['rhs_evaluations']} "
              f"rhs, {st['events']} contacts; solve median / best {statistics.median(solves):.3f}"
              f" / {min(solves):.3f} s")
        t_mono = statistics.median(mono_times)
        print(f"monolithic numba DOPRI5 (no events, no output): {steps} steps, {rej} rejected, "
              f"{nfev} rhs; median / best {t_mono:.3f} / {min(mono_times):.3f} s; framework / "
              f"monolithic = {statistics.median(solves) / t_mono:.2f} (medians), "
              f"{min(solves) / min(mono_times):.2f} (bests)")
        # second `rattle run` of the same topology in a fresh process: compile/cache phase
        out = subprocess.run([sys.executable, "-m", "rattle", "run", path, "-o",
                              os.path.join(tmp, "r.h5"), "--set", "clutch.k=720"],
                             capture_output=True, text=True)
        line = [l for l in out.stdout.splitlines() if l.startswith("time:")]
        print("second `rattle run` (fresh process):", line[0] if line else out.stdout + out.stderr)
        if args.skip_scipy:
            return
        f = mono.ivp_rhs(arr, y0.size)
        f(0.0, y0)  # compile
        # solve_ivp's error test is atol + rtol |y| for every state: with the same atol it is
        # looser than rattle's on the positions and speeds, so it takes no more steps
        t0 = time.perf_counter()
        sol = solve_ivp(f, (0.0, args.t_end), y0, method="RK45", rtol=1e-6, atol=atol,
                        max_step=hmax)
        t_ivp = time.perf_counter() - t0
        print(f"solve_ivp RK45 (numba rhs): {sol.t.size - 1} steps, {sol.nfev} rhs, "
              f"{t_ivp:.2f} s, status {sol.status}")
        ratio = t_ivp / statistics.median(solves)
        print(f"speed-up of rattle's compiled loop over solve_ivp: {ratio:.0f}x")
        w_r = r.final_state[lay.ndof:2 * lay.ndof]
        w_i = sol.y[lay.ndof:2 * lay.ndof, -1]
        main_dofs = [d.index for d in lay.dofs if d.name in ("flywheel", "wheel")]
        print("final speeds flywheel, wheel (rattle vs solve_ivp):",
              [f"{w_r[i]:.6f}/{w_i[i]:.6f}" for i in main_dofs])


if __name__ == "__main__":
    main()

"""A generated driveline of any size, for the tests and ``benchmarks/bench_scale.py``.

``sections`` shaft sections in a chain (a flywheel driven by a pulsating torque, the
sections joined by torsional springs, the last one to a vehicle inertia through a half
shaft); on every section an idle gear on a backlash mesh with a speed-dependent drag:
2 sections + 2 degrees of freedom, every idle gear a rattling pair.

``irregular``: the drags' tables alternate between 4 and 5 points, so the drags are not
laid out at equal strides and the generated system calls them from its index table
(``rattle/core/callsites.py``), as it would a large model written by hand.
"""

_DRAG = "[[-1000, 0.08], [-1, 0.08], [1, -0.08], [1000, -0.08]]"
_DRAG5 = "[[-1000, 0.08], [-1, 0.08], [0, 0], [1, -0.08], [1000, -0.08]]"


def scale_model(sections, t_end=0.01, sample_rate="20 kHz", name=None, irregular=False):
    """The YAML text of the generated driveline (2 * sections + 2 DOF)."""
    lines = [
        "rattle: 1",
        f"name: {name or f'chain{sections}'}",
        "blocks:",
        "  flywheel: {type: inertia, J: 0.12 kg m^2}",
        "  car: {type: inertia, J: 120 kg m^2}",
        "  engine:",
        "    type: torque_source",
        "    mode: time_table",
        "    connect: {flange: flywheel}",
        "    table: [[0, 40], [0.0025, 100], [0.005, 40], [0.0075, -20], [0.01, 40],",
        "            [0.0125, 100], [0.015, 40], [0.0175, -20], [0.02, 40]]",
    ]
    previous = "flywheel"
    for i in range(sections):
        lines += [
            f"  s{i}: {{type: inertia, J: 4.0e-3 kg m^2}}",
            f"  k{i}: {{type: spring_damper, k: 2.0e4 N m/rad, c: 1.0 N m s/rad, "
            f"connect: {{a: {previous}, b: s{i}}}}}",
            f"  idler{i}: {{type: inertia, J: 6.5e-4 kg m^2}}",
            f"  mesh{i}: {{type: gear_mesh, connect: {{a: s{i}, b: idler{i}}}, "
            f"base_radius_a: 30 mm, base_radius_b: 40 mm, k: 2.0e8 N/m, c: 600 N s/m, "
            f"backlash: 0.1 mm}}",
            f"  drag{i}: {{type: torque_source, mode: speed_table, "
            f"connect: {{flange: idler{i}}}, "
            f"table: {_DRAG5 if irregular and i % 2 else _DRAG}}}",
        ]
        previous = f"s{i}"
    lines += [
        f"  halfshaft: {{type: spring_damper, k: 8000 N m/rad, c: 10 N m s/rad, "
        f"connect: {{a: {previous}, b: car}}}}",
        "initial:",
        "  steady: {body: flywheel, omega: 1500 rpm}",
        f"scenario: {{t_end: {t_end} s, sample_rate: {sample_rate}}}",
        "solver: {method: dopri5}",
    ]
    return "\n".join(lines) + "\n"

"""The small two-gear model every study test runs (0.02 s): numba compiles it at most once."""

PAIR = """\
rattle: 1
name: NAME
PLUGINSblocks:
  driver: {type: inertia, J: 0.05 kg m^2}
  idler:  {type: inertia, J: 6.5e-4 kg m^2}
  mesh:
    type: gear_mesh
    connect: {a: driver, b: idler}
    base_radius_a: 30 mm
    base_radius_b: 40 mm
    k: 2e8 N/m
    c: 500 N s/m
    backlash: 0.1 mm
  drag: {type: torque_source, torque: -0.08 N m, connect: {flange: idler}}
  drive:
    type: torque_source
    mode: time_table
    connect: {flange: driver}
    table: [[0, 0], [0.005, 3], [0.01, -3], [0.015, 3], [0.02, -3]]
EXTRAinitial:
  steady: {body: driver, omega: 1000 rpm}
scenario: {t_end: 0.02 s, sample_rate: 10 kHz}
"""


def pair_model(name, plugin=None, extra=""):
    """The model's YAML, named ``name``, with a plugin file and extra block lines."""
    return (PAIR.replace("NAME", name)
            .replace("PLUGINS", f"plugins: [{plugin}]\n" if plugin else "")
            .replace("EXTRA", extra))

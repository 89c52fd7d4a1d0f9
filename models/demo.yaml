# A small demo driveline: a pulsating torque drives a flywheel; a clutch spring passes it to
# an input shaft that drives an output shaft through a loaded mesh and an idle gear through
# an unloaded one (backlash 0.1 mm) that carries a speed-dependent drag. The output shaft
# drives an equivalent vehicle inertia through a half shaft.
rattle: 1
name: demo
blocks:
  flywheel: {type: inertia, J: 0.12 kg m^2}
  input:    {type: inertia, J: 4.0e-3 kg m^2}
  output:   {type: inertia, J: 8.0e-3 kg m^2}
  idler:    {type: inertia, J: 6.5e-4 kg m^2}
  car:      {type: inertia, J: 120 kg m^2}
  engine:
    type: torque_source
    mode: time_table
    connect: {flange: flywheel}
    # 40 N m mean with a 100 Hz pulsation of +-60 N m (a crude firing pulse)
    table: [[0, 40], [0.0025, 100], [0.005, 40], [0.0075, -20], [0.01, 40], [0.0125, 100],
            [0.015, 40], [0.0175, -20], [0.02, 40], [0.0225, 100], [0.025, 40], [0.0275, -20],
            [0.03, 40], [0.0325, 100], [0.035, 40], [0.0375, -20], [0.04, 40]]
  clutch:   {type: spring_damper, k: 600 N m/rad, c: 1.0 N m s/rad, connect: {a: flywheel, b: input}}
  mesh1:
    type: gear_mesh
    connect: {a: input, b: output}
    base_radius_a: 20 mm
    base_radius_b: 50 mm
    k: 3.0e8 N/m
    c: 1500 N s/m
    backlash: 0.08 mm
  rattle2:
    type: gear_mesh
    connect: {a: input, b: idler}
    base_radius_a: 30 mm
    base_radius_b: 40 mm
    k: 2.0e8 N/m
    c: 600 N s/m
    backlash: 0.1 mm
  drag2:
    type: torque_source
    mode: speed_table
    connect: {flange: idler}
    table: [[-1000, 0.08], [-1, 0.08], [1, -0.08], [1000, -0.08]]
  halfshaft: {type: spring_damper, k: 8000 N m/rad, c: 10 N m s/rad, connect: {a: output, b: car}}
initial:
  steady: {body: flywheel, omega: 1500 rpm}
scenario: {t_end: 0.2 s, sample_rate: 20 kHz}
# rattle's default error control (rtol 1e-7, speeds relative, no contact step cap),
# chosen by the convergence study of the reference launch (benchmarks/convergence.py)
solver: {method: dopri5}

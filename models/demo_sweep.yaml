# A small design study of the built-in demo model: the backlash of the unloaded pair
# rattle2 against the idle gear's inertia, full factorial, with three runs per point whose
# initial idler angle differs by a few nanoradians (rattle impacts are chaotic: compare the
# ensemble's mean and spread, not single runs).
#
#   rattle sweep models/demo_sweep.yaml -o demo_sweep.h5
rattle_study: 1
name: demo_sweep
model: demo                          # the built-in models/demo.yaml
set:
  scenario.sample_rate: 10 kHz
t_end: 0.1 s
vary:
  rattle2.backlash: [0.06 mm, 0.08 mm, 0.10 mm, 0.12 mm]
  idler.J: {linspace: [4.0e-4 kg m^2, 9.0e-4 kg m^2], num: 3}
design: grid
ensemble:
  size: 3
  seed: 1
  perturb: {path: initial.idler.theta, scale: 1e-9 rad}
metrics: [rattle2.*, final.*]
save_series: false

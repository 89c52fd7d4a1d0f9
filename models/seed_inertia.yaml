# The seed's idle-gear inertia study (section 4.3, Figs. 16-19) in the 1st-gear WOT launch
# of the reference car: the inertia of the 2nd-gear wheel G2 over 6.05e-4 .. 7.25e-4 kg m^2
# and of the 3rd-gear wheel P3 over 1.35e-4 .. 2.55e-4 kg m^2 (the seed's ranges), varied
# together (one-at-a-time is a list design; both are independent pairs), with an ensemble
# of 4 perturbed runs per point.
#
#   rattle sweep models/seed_inertia.yaml -o seed_inertia.h5
#   rattle report seed_inertia.h5
rattle_study: 1
name: seed_inertia
model: reference
set:
  scenario.sample_rate: 2 kHz
t_end: 0.8 s
vary: [J_G2, J_P3]
design:
  type: list
  rows: [[6.05e-4 kg m^2, 1.35e-4 kg m^2], [6.45e-4 kg m^2, 1.75e-4 kg m^2],
         [6.85e-4 kg m^2, 2.15e-4 kg m^2], [7.25e-4 kg m^2, 2.55e-4 kg m^2]]
ensemble:
  size: 4
  seed: 16
  perturb: {path: initial.G2.theta, scale: 1e-9 rad}
metrics: ["mesh2.*", "mesh3.*", "mesh4.*", "mesh5.*"]

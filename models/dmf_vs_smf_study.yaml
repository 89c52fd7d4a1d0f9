# Dual-mass against single-mass flywheel over the reference launch (1st gear, wide-open
# throttle, 1000 rpm to about 3860 rpm in 1.6 s): rattle of the idle pairs mesh2..mesh5.
#
# One model, two variants (design rows):
#   dmf: models/reference_dmf.yaml as it is (primary 0.108 + secondary 0.049 kg m^2 on arc
#        springs);
#   smf: the arc springs locked (dmf.coupling: locked merges primary and secondary into one
#        body) and primary.J = 0.071 kg m^2, so the flywheel is 0.071 + 0.049 = 0.12 kg m^2:
#        exactly the single-mass models/reference.yaml.
# Rattle is chaotic: each variant runs as an ensemble of 8 whose 2nd-gear wheel starts a
# few nanoradians apart; compare the members' mean and spread (docs/physics.md, section
# "Dual-mass flywheel", has the numbers).
#
#   rattle sweep models/dmf_vs_smf_study.yaml -o dmf_vs_smf.h5
rattle_study: 1
name: dmf_vs_smf
model: reference_dmf.yaml
vary: [dmf.coupling, primary.J]
design:
  type: list
  rows:
    - [arc_springs, 0.108 kg m^2]   # point 0: dual-mass flywheel
    - [locked, 0.071 kg m^2]        # point 1: single-mass flywheel (the reference)
ensemble:
  size: 8
  seed: 12
  perturb: {path: initial.G2.theta, scale: 1e-9 rad}
metrics: [mesh2.*, mesh3.*, mesh4.*, mesh5.*]
save_series: false

# The seed's backlash study (section 4.2, Figs. 12-15): the backlash of the transmission
# pairs from 0.06 to 0.12 mm (the manufacturer's range) in the 1st-gear WOT launch of the
# reference car. Every unloaded pair (mesh2..mesh5) has the same backlash in each run (the
# model parameter "backlash"); the impact count, the force and the rattle power of each
# pair are compared against it, over an ensemble of 4 runs per point whose initial angle of
# the 2nd gear differs by a few nanoradians (rattle impacts are chaotic).
#
#   rattle sweep models/seed_backlash.yaml -o seed_backlash.h5
#   rattle report seed_backlash.h5
rattle_study: 1
name: seed_backlash
model: reference
set:
  scenario.sample_rate: 2 kHz
t_end: 0.8 s                      # engine 1000 -> about 2500 rpm
vary:
  backlash: [0.06 mm, 0.08 mm, 0.10 mm, 0.12 mm]
design: grid
ensemble:
  size: 4
  seed: 12
  perturb: {path: initial.G2.theta, scale: 1e-9 rad}
metrics: ["mesh2.*", "mesh3.*", "mesh4.*", "mesh5.*"]

# Modelica's CoupledClutches (models/coupled_clutches.yaml, which has the ideal clutch of
# Modelica's semantics, ideal_clutch) with rattle's elasto-plastic friction_clutch instead:
# a bristle that carries the stuck torque elastically (z_max), for comparison with the
# ideal law; benchmarks/clutch_exactness.py measures how far it is (README there, "Clutch
# exactness") and tests/blocks/test_friction_clutch.py checks it against the event-based
# solution of the ideal law.
#
# Modelica Standard Library 4.x, Mechanics.Rotational.Examples.CoupledClutches: a
# variable-structure drive train of four inertias in a row joined by three Coulomb clutches
# that engage and release by time tables (parameters restated in docs/sources.md 5.4; no
# reference results are published with them). tests/blocks/test_friction_clutch.py compares
# it with an event-based solution of the same Coulomb law (stuck / sliding / free
# modes, exact breakaway), which is the Modelica clutch's semantics.
#
# The Modelica clutch: fn = fn_max f_normalized, fn_max = 20 N, free while fn <= 0; sliding
# tau = cgeo fn mu sign(w_rel) with cgeo = 1 and mu = 0.5; stuck while the torque it must
# carry stays within peak cgeo mu fn, peak = 1.1. Here: R_eff = 1 m and one surface make
# cgeo = 1; mu_s = peak mu = 0.55; the Stribeck speed v_s = 1e-3 rad/s (speeds are 1-10 rad/s)
# makes the drop from mu_s to mu_k after breakaway nearly immediate, as in Modelica (with
# 0.01 rad/s the slow slip after clutch 1's breakaway at 0.83 s stays near mu_s and locks
# 5.4 ms late; with 1e-3 every lock is within 0.6 ms of the ideal one, for 7 % more steps:
# benchmarks/clutch_exactness.py); z_max = 1e-4 rad bounds the twist of a stuck clutch.
rattle: 1
name: coupled_clutches_bristle
description: Modelica CoupledClutches with elasto-plastic friction clutches (bristle)

parameters:
  z_max: 1e-4 rad

blocks:
  J1: {type: inertia, J: 1 kg m^2}
  J2: {type: inertia, J: 1 kg m^2}
  J3: {type: inertia, J: 1 kg m^2}
  J4: {type: inertia, J: 1 kg m^2}
  # tau = 10 sin(2 pi 5 t) N m on J1 (reaction on the housing)
  drive: {type: harmonic_torque, connect: {flange: J1}, by: time, frequency: 5 Hz,
          amplitudes: [10 N m], orders: [1], phases: [-1.5707963267948966]}
  # f_normalized of clutch 1: sin(2 pi 0.2 t + pi/2) = cos(0.4 pi t), tabulated every
  # 10 ms (interpolation error below 2e-4 of fn_max; exact zero at 1.25 s)
  f1:
    type: signal_table
    table: [
      [0.00, 1.0000000000], [0.01, 0.9999210442], [0.02, 0.9996841893], [0.03, 0.9992894726],
      [0.04, 0.9987369566], [0.05, 0.9980267284], [0.06, 0.9971589003], [0.07, 0.9961336091],
      [0.08, 0.9949510170], [0.09, 0.9936113105], [0.10, 0.9921147013], [0.11, 0.9904614257],
      [0.12, 0.9886517447], [0.13, 0.9866859442], [0.14, 0.9845643345], [0.15, 0.9822872507],
      [0.16, 0.9798550524], [0.17, 0.9772681236], [0.18, 0.9745268728], [0.19, 0.9716317329],
      [0.20, 0.9685831611], [0.21, 0.9653816388], [0.22, 0.9620276716], [0.23, 0.9585217890],
      [0.24, 0.9548645447], [0.25, 0.9510565163], [0.26, 0.9470983050], [0.27, 0.9429905359],
      [0.28, 0.9387338577], [0.29, 0.9343289425], [0.30, 0.9297764859], [0.31, 0.9250772068],
      [0.32, 0.9202318474], [0.33, 0.9152411726], [0.34, 0.9101059707], [0.35, 0.9048270525],
      [0.36, 0.8994052516], [0.37, 0.8938414242], [0.38, 0.8881364488], [0.39, 0.8822912264],
      [0.40, 0.8763066800], [0.41, 0.8701837547], [0.42, 0.8639234172], [0.43, 0.8575266562],
      [0.44, 0.8509944818], [0.45, 0.8443279255], [0.46, 0.8375280400], [0.47, 0.8305958992],
      [0.48, 0.8235325976], [0.49, 0.8163392507], [0.50, 0.8090169944], [0.51, 0.8015669849],
      [0.52, 0.7939903986], [0.53, 0.7862884321], [0.54, 0.7784623016], [0.55, 0.7705132428],
      [0.56, 0.7624425110], [0.57, 0.7542513807], [0.58, 0.7459411454], [0.59, 0.7375131174],
      [0.60, 0.7289686274], [0.61, 0.7203090249], [0.62, 0.7115356772], [0.63, 0.7026499698],
      [0.64, 0.6936533058], [0.65, 0.6845471059], [0.66, 0.6753328081], [0.67, 0.6660118674],
      [0.68, 0.6565857558], [0.69, 0.6470559616], [0.70, 0.6374239897], [0.71, 0.6276913613],
      [0.72, 0.6178596131], [0.73, 0.6079302977], [0.74, 0.5979049831], [0.75, 0.5877852523],
      [0.76, 0.5775727034], [0.77, 0.5672689491], [0.78, 0.5568756165], [0.79, 0.5463943467],
      [0.80, 0.5358267950], [0.81, 0.5251746300], [0.82, 0.5144395338], [0.83, 0.5036232016],
      [0.84, 0.4927273415], [0.85, 0.4817536741], [0.86, 0.4707039322], [0.87, 0.4595798606],
      [0.88, 0.4483832161], [0.89, 0.4371157667], [0.90, 0.4257792916], [0.91, 0.4143755810],
      [0.92, 0.4029064357], [0.93, 0.3913736668], [0.94, 0.3797790955], [0.95, 0.3681245527],
      [0.96, 0.3564118787], [0.97, 0.3446429232], [0.98, 0.3328195445], [0.99, 0.3209436098],
      [1.00, 0.3090169944], [1.01, 0.2970415816], [1.02, 0.2850192625], [1.03, 0.2729519355],
      [1.04, 0.2608415063], [1.05, 0.2486898872], [1.06, 0.2364989970], [1.07, 0.2242707609],
      [1.08, 0.2120071099], [1.09, 0.1997099805], [1.10, 0.1873813146], [1.11, 0.1750230590],
      [1.12, 0.1626371652], [1.13, 0.1502255891], [1.14, 0.1377902907], [1.15, 0.1253332336],
      [1.16, 0.1128563849], [1.17, 0.1003617149], [1.18, 0.0878511966], [1.19, 0.0753268055],
      [1.20, 0.0627905195], [1.21, 0.0502443182], [1.22, 0.0376901827], [1.23, 0.0251300954],
      [1.24, 0.0125660399], [1.25, 0.0000000000], [1.26, -0.0125660399], [1.27, -0.0251300954],
      [1.28, -0.0376901827], [1.29, -0.0502443182], [1.30, -0.0627905195], [1.31, -0.0753268055],
      [1.32, -0.0878511966], [1.33, -0.1003617149], [1.34, -0.1128563849], [1.35, -0.1253332336],
      [1.36, -0.1377902907], [1.37, -0.1502255891], [1.38, -0.1626371652], [1.39, -0.1750230590],
      [1.40, -0.1873813146], [1.41, -0.1997099805], [1.42, -0.2120071099], [1.43, -0.2242707609],
      [1.44, -0.2364989970], [1.45, -0.2486898872], [1.46, -0.2608415063], [1.47, -0.2729519355],
      [1.48, -0.2850192625], [1.49, -0.2970415816], [1.50, -0.3090169944]
    ]
  f2: {type: signal_table, table: [[0, 0], [0.399999 s, 0], [0.4 s, 1], [1.5 s, 1]]}  # step at 0.4 s
  f3: {type: signal_table, table: [[0, 0], [0.899999 s, 0], [0.9 s, 1], [1.5 s, 1]]}  # step at 0.9 s
  clutch1: &clutch
    type: friction_clutch
    connect: {a: J1, b: J2}
    inputs: {engagement: f1.value}
    normal_force: 20 N
    mu_k: 0.5
    mu_s: 0.55
    v_s: 1e-3 rad/s
    R_eff: 1 m
    n_surfaces: 1
    z_max: $z_max
  clutch2:
    <<: *clutch
    connect: {a: J2, b: J3}
    inputs: {engagement: f2.value}
  clutch3:
    <<: *clutch
    connect: {a: J3, b: J4}
    inputs: {engagement: f3.value}

initial:
  J1: {omega: 10 rad/s}

scenario: {t_end: 1.5 s, sample_rate: 2 kHz}   # Modelica's output interval 0.5 ms
solver: {method: dopri5, rtol: 1e-8}

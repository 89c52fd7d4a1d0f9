# Dual-clutch box in 3rd, 4th pre-selected: the open clutch's drag against the even shaft's rattle.
#
# A wet dual-clutch transmission: the engine drives, through a torsional damper, the clutch
# basket that both clutches share. Clutch K1 is closed and carries the engine torque into the
# odd input shaft and 3rd gear; clutch K2 is open, and its oil film only drags the even input
# shaft, T_drag = c_drag (omega_basket - omega_even) (a spring_damper with k = 0). 4th gear is
# pre-selected on the even shaft (its synchroniser engaged), so the even shaft turns with the
# output shaft through 4th gear's mesh, loaded by nothing but the drag: as the odd shaft turns
# 4/3 as fast as the even one, the drag pushes the even shaft ahead and holds its pinion on
# the drive flank of 4th's mesh, while the firing pulsation that reaches the output shaft
# shakes it. Where the drag torque is below the even shaft's inertia torque J_even alpha the
# pinion leaves its flank and rattles (README, "Driving scenarios").
#
# Sources: "LIT N" is section N of docs/sources.md; "reference" is models/reference.yaml (the
# seed's car, whose 3rd and 4th gear pairs and damper stages are used here). The values not
# taken from there are our estimates, said where they are. Left out: the dual-mass flywheel
# that most dual-clutch boxes have (a plain flywheel and damper, as the reference), the
# idling gears of the other pairs, the final drive's backlash (the car is an inertia
# referred to the gearbox output through a lossless 4.0:1 final drive).
rattle: 1
name: dct_preselected_rattle
description: DCT in 3rd, 4th pre-selected on the even shaft, open-clutch drag vs rattle

parameters:
  # viscous drag coefficient of the open wet clutch K2. Wet multi-plate clutches drag about
  # 0.5-5 N m open at 1000-2000 rpm of slip, falling as the oil warms (our estimate from the
  # wet-clutch drag literature, e.g. the drag-torque measurements of Iqbal et al. 2013 and
  # Pahlovy et al. 2016, which we have not reproduced here); here the slip is about
  # 52 rad/s (500 rpm), so 0.01 N m s/rad is a warm, lightly wetted clutch (0.5 N m) and
  # 0.06 N m s/rad a cold one, or one with a high cooling-oil flow (3 N m). The README
  # compares the two.
  c_drag: 0.01 N m s/rad
  backlash: 0.09 mm        # every gear pair (reference: seed 4.2 range 0.06-0.12 mm)

blocks:
  # ---------------------------------------------------------------- engine and damper
  flywheel: {type: inertia, J: 0.12 kg m^2}      # flywheel, 1.6 L (LIT 6: 0.08-0.20)
  # Part load at a steady 2000 rpm: the mean torque balances the road load (11.4 N m at the
  # crank at 42 km/h in 3rd) and the open clutch's drag loss (27 W at the model's c_drag,
  # 0.13 N m; at 0.06 N m s/rad the car slows by under 0.1 % a second); firing orders 2
  # and 4 of an in-line four (LIT 6), the gas torque less the 2nd-order inertia torque:
  # 50 and 15 N m, our estimate of the part-load split of the driving scenarios at 2000 rpm
  # (README).
  engine:
    type: engine
    connect: {flange: flywheel}
    mode: constant
    torque: 11.6 N m
    cylinders: 4
    orders: [2, 4]
    amplitudes: [50 N m, 15 N m]
  basket: {type: inertia, J: 8.0e-3 kg m^2}      # damper secondary + the clutches' common
                                                  # outer basket (our estimate)
  damper:
    type: clutch_damper
    connect: {a: flywheel, b: basket}
    # the reference's clutch-disc damper stages (LIT 6: pre-damper, main stage, end stop)
    drive_stages: [[2.5 deg, 15, 0.5], [11 deg, 950, 7.5]]
    coast_stages: [[2.5 deg, 15, 0.5], [7 deg, 600, 5.0]]
    k_stop: 2.0e4
    hysteresis: elastoplastic

  # ---------------------------------------------------------------- odd shaft: K1 closed, 3rd
  # K1's inner carrier, the odd (inner, solid) input shaft and its 3rd pinion (z 24), one
  # body; the closed clutch is stiff against the shaft's torsion, so it is lumped with it
  P3: {type: inertia, J: 2.5e-3 kg m^2}          # carrier 2.0e-3 + shaft and pinion (estimate)
  odd_shaft: {type: spring_damper, sections: [[25 mm, 0, 250 mm]], c: 1.0,
              connect: {a: basket, b: P3}}        # steel, E 210 GPa (reference's shaft law)

  # ---------------------------------------------------------------- even shaft: K2 open, 4th
  # K2's inner carrier, the even (outer, hollow) input shaft and its 4th pinion (z 28), one
  # body (our estimate: a hollow shaft with a larger carrier)
  P4: {type: inertia, J: 3.0e-3 kg m^2}
  drag: {type: spring_damper, k: 0, c: $c_drag, connect: {a: basket, b: P4}}   # open K2

  # ---------------------------------------------------------------- output shaft
  out: {type: inertia, J: 1.4e-3 kg m^2}         # output shaft + synchroniser hubs
  G3: {type: inertia, J: 4.0e-4 kg m^2}          # 3rd wheel (z 32), reference
  G4: {type: inertia, J: 2.3e-4 kg m^2}          # 4th wheel (z 28), reference
  sync3: {type: synchronizer, connect: {hub: out, gear: G3}, engaged: true}   # 3rd engaged
  sync4: {type: synchronizer, connect: {hub: out, gear: G4}, engaged: true}   # 4th pre-selected
  # the reference's 3rd and 4th pairs (base radii, stiffness, damping); a is the pinion on
  # the input shaft, so +1 is the flank on which the input shaft drives the output
  mesh3: {type: gear_mesh, connect: {a: P3, b: G3}, base_radius_a: 28.19 mm,
          base_radius_b: 37.59 mm, k: 3.1e8, c: 860, backlash: $backlash}
  mesh4: {type: gear_mesh, connect: {a: P4, b: G4}, base_radius_a: 32.89 mm,
          base_radius_b: 32.89 mm, k: 3.1e8, c: 860, backlash: $backlash}

  # ---------------------------------------------------------------- car at the gearbox output
  # through a 4.0:1 final drive (lossless, no backlash): half shafts 1.2e4 N m/rad and
  # 40 N m s/rad (reference) / 4.0^2; the car (1250 kg at r 0.30 m) and its four wheels
  # (4.6 kg m^2, reference) as (m r^2 + J_w) / 4.0^2
  halfshaft: {type: spring_damper, k: 750 N m/rad, c: 2.5 N m s/rad, connect: {a: out, b: car}}
  car: {type: inertia, J: 7.32 kg m^2}
  # road load at the gearbox output: rolling resistance 0.012 m g and the aerodynamic drag
  # (C_D 0.32, A 2.1 m^2, air 1.2 kg/m^3, reference) at 42.4 km/h (1500 rpm at the output):
  # 147 + 56 = 203 N at the wheel, 15.2 N m at the output shaft, taken as viscous about this
  # speed (our simplification for a steady run)
  road: {type: housing_drag, connect: {flange: car}, c: 0.097 N m s/rad}

initial:
  steady: {body: flywheel, omega: 2000 rpm}

scenario: {t_end: 1 s, sample_rate: 10 kHz}
# rattle's default error control (as models/reference.yaml)
solver: {method: dopri5}

# The reference car with a crank_engine (cylinder pressure and slider-crank) for its engine:
# The seed's car (Wu & Wu 2016, Fig. 7): a front-wheel-drive passenger car with a two-shaft
# five-speed manual transmission, fully coupled, launched at wide-open throttle in 1st gear
# right after full clutch engagement (seed section 4.1).
#
# models/reference.yaml with the engine block replaced by crank_engine (issue 12 item 2):
# the same mean torque, harmonics from a cylinder-pressure curve and the slider-crank.
# The flywheel inertia is kept at the reference's 0.12 kg m^2 (flywheel, clutch cover, crank
# and rotating con-rod masses); the mean reciprocating inertia, 4 m_rec r^2 (1/2 + ...) =
# 1.7e-3 kg m^2, is left out (torque-only form, docs/physics.md 13.3).
#
# The seed prints no parameter table. Every value below is a published passenger-car value or
# follows from one; the source is given next to it. "LIT N" is section N of the project's
# docs/sources.md (literature and parameter values, with full references), "PHY N" section N
# of the project's docs/physics.md (the physics manual); both are in the rattle repository.
# Where a value is our own engineering estimate it says so.
#
# Gear geometry (our design, consistent): spur gears, normal module m = 2.5 mm, pressure angle
# 20 deg, centre distance 70 mm, so every pair has z1 + z2 = 56 teeth and base radii
# R_b = m z cos(20 deg) / 2 that fit the shared centre distance:
#   1st 13/43 (3.31), 2nd 19/37 (1.95), 3rd 24/32 (1.33), 4th 28/28 (1.00), 5th 31/25 (0.81)
#   (typical 5-speed ratios 3.45/1.94/1.29/0.97/0.80, LIT 6 ranges z = 15-50, m 1.75-3 mm).
# Final drive: m = 3 mm, 17/68 (4.00), centre distance 127.5 mm.
# Backlash 0.09 mm on the line of action (manufacturer range 0.06-0.12 mm, seed 4.2).
# Mesh stiffness k = c_gamma * face width = 17 N/(mm um) * 18 mm = 3.1e8 N/m (ISO 6336,
# LIT 6); final drive face 25 mm: 4.3e8 N/m. Mesh damping c = 2 zeta sqrt(k m_eq) with
# zeta = 0.05 (LIT 6: 0.03-0.1).
# Idle-gear drags as the seed's eq. 38-44: 2nd gear bearing + oil shear + churning; 3rd, 4th,
# 5th bearing only. The 1st gear wheel (idle in the other gears) gets a bearing too.
rattle: 1
name: reference_crank
description: Seed car, 1st-gear WOT launch, engine torque from the crank train (crank_engine)

parameters:
  gear: 1                 # selected gear: the synchroniser of this gear is engaged
  oil_temperature: 80 degC  # sump temperature of a warm gearbox
  backlash: 0.09 mm       # every transmission pair (seed 4.2 range 0.06-0.12 mm)
  coupling: full          # full (default) or one_way: the seed's section 2 approximation
  J_G2: 6.5e-4 kg m^2     # seed 4.3 range 6.05e-4 .. 7.25e-4
  J_P3: 1.9e-4 kg m^2     # seed 4.3 range 1.35e-4 .. 2.55e-4

blocks:
  # ---------------------------------------------------------------- engine and clutch
  flywheel: {type: inertia, J: 0.12 kg m^2}      # flywheel + clutch cover, 1.6 L (LIT 6: 0.08-0.20)
  engine:
    type: crank_engine                            # docs/physics.md section 13
    connect: {flange: flywheel}
    # 1.6 L in-line four, 1596 cm^3: bore 79.0 mm x stroke 81.4 mm (Ford Sigma / Zetec-SE
    # 1.6 manufacturer data, docs/physics.md 13.7); con-rod 133 mm (lambda = 0.31) and the
    # reciprocating mass 0.5 kg per cylinder (piston, rings, pin, small end; LIT 6) are
    # typical values, not this engine's published ones
    cylinders: 4
    bore: 79.0 mm
    stroke: 81.4 mm
    con_rod: 133 mm
    m_rec: 0.5 kg
    firing_angles: [0 deg, 540 deg, 180 deg, 360 deg]   # firing order 1-3-4-2
    # default closed-cycle pressure curve (polytropic n = 1.3, Wiebe a = 5, m = 2, burn
    # from 15 deg before TDC over 50 deg, compression ratio 10.5), scaled so that the cycle
    # mean follows the reference model's full-load curve: same mean torque, the harmonics
    # now come from the pressure curve and the crank train
    compression_ratio: 10.5
    full_load: [[800 rpm, 105], [1500 rpm, 125], [2500 rpm, 140], [3500 rpm, 150],
                [4500 rpm, 152], [5500 rpm, 140], [6500 rpm, 120]]
    inputs: {throttle: 1.0}                       # wide-open throttle
  hub: {type: inertia, J: 2.5e-3 kg m^2}         # clutch disc hub (LIT 6: 0.002-0.01)
  clutch:
    type: clutch_damper
    connect: {a: flywheel, b: hub}
    # pre-damper and main stage, then an end stop (LIT 6: pre-damper 5-30 N m/rad over
    # +-2-5 deg, 0.2-1 N m; main 300-1500 N m/rad to +-8-15 deg, 2-15 N m)
    drive_stages: [[2.5 deg, 15, 0.5], [11 deg, 950, 7.5]]
    coast_stages: [[2.5 deg, 15, 0.5], [7 deg, 600, 5.0]]
    k_stop: 2.0e4
    hysteresis: elastoplastic

  # ---------------------------------------------------------------- input shaft
  # bodies along the shaft (seed order): P1, P0 (reverse), P2, S2 (3/4 synchro), S3 (5th)
  P1: {type: inertia, J: 3.0e-4 kg m^2}          # 1st pinion (z 13), integral with the shaft
  P0: {type: inertia, J: 2.5e-4 kg m^2}          # reverse pinion
  P2: {type: inertia, J: 4.5e-4 kg m^2}          # 2nd pinion (z 19)
  S2: {type: inertia, J: 1.2e-3 kg m^2}          # 3/4 synchroniser hub + sleeve
  S3: {type: inertia, J: 1.0e-3 kg m^2}          # 5th synchroniser hub + sleeve
  # shaft sections, steel E = 210 GPa, poisson 0.3 (seed eq. 18-19, LIT 6); c: light
  # structural damping (our estimate)
  in_0: {type: spring_damper, sections: [[25 mm, 0, 120 mm]], c: 1.0, connect: {a: hub, b: P1}}
  in_1: {type: spring_damper, sections: [[28 mm, 0, 30 mm]], c: 1.0, connect: {a: P1, b: P0}}
  in_2: {type: spring_damper, sections: [[28 mm, 0, 35 mm]], c: 1.0, connect: {a: P0, b: P2}}
  in_3: {type: spring_damper, sections: [[30 mm, 0, 60 mm]], c: 1.0, connect: {a: P2, b: S2}}
  in_4: {type: spring_damper, sections: [[28 mm, 0, 70 mm]], c: 1.0, connect: {a: S2, b: S3}}
  # gears idling on the input shaft (3rd, 4th, 5th wheels), solid-disc estimates
  # rho pi B r^4 / 2 x 0.7 (web and bore), B = 18 mm
  P3: {type: inertia, J: $J_P3}                  # z 24
  P4: {type: inertia, J: 2.6e-4 kg m^2}          # z 28
  P5: {type: inertia, J: 3.2e-4 kg m^2}          # z 31

  # ---------------------------------------------------------------- output shaft
  FD1: {type: inertia, J: 5.0e-4 kg m^2}         # final-drive pinion (z 17)
  S1: {type: inertia, J: 1.4e-3 kg m^2}          # 1/2 synchroniser hub + sleeve
  G3: {type: inertia, J: 4.0e-4 kg m^2}          # 3rd wheel (z 32), fixed on the shaft
  G4: {type: inertia, J: 2.3e-4 kg m^2}          # 4th wheel (z 28)
  G5: {type: inertia, J: 1.5e-4 kg m^2}          # 5th wheel (z 25)
  out_0: {type: spring_damper, sections: [[32 mm, 0, 40 mm]], c: 1.0, connect: {a: FD1, b: S1}}
  out_1: {type: spring_damper, sections: [[30 mm, 0, 50 mm]], c: 1.0, connect: {a: S1, b: G3}}
  out_2: {type: spring_damper, sections: [[30 mm, 0, 30 mm]], c: 1.0, connect: {a: G3, b: G4}}
  out_3: {type: spring_damper, sections: [[28 mm, 0, 30 mm]], c: 1.0, connect: {a: G4, b: G5}}
  # gears idling on the output shaft (1st and 2nd wheels)
  G1: {type: inertia, J: 1.8e-3 kg m^2}          # z 43
  G2: {type: inertia, J: $J_G2}                  # z 37

  # ---------------------------------------------------------------- synchronisers
  sync1: {type: synchronizer, connect: {hub: S1, gear: G1}, gear_number: 1, selected: $gear}
  sync2: {type: synchronizer, connect: {hub: S1, gear: G2}, gear_number: 2, selected: $gear}
  sync3: {type: synchronizer, connect: {hub: S2, gear: P3}, gear_number: 3, selected: $gear}
  sync4: {type: synchronizer, connect: {hub: S2, gear: P4}, gear_number: 4, selected: $gear}
  sync5: {type: synchronizer, connect: {hub: S3, gear: P5}, gear_number: 5, selected: $gear}

  # ---------------------------------------------------------------- gear meshes
  # X = R_a theta_a - R_b theta_b with a the gear fixed on its shaft (the rattle driver)
  mesh1: {type: gear_mesh, connect: {a: P1, b: G1}, base_radius_a: 15.27 mm,
          base_radius_b: 50.51 mm, k: 3.1e8, c: 1800, backlash: $backlash}
  mesh2: {type: gear_mesh, connect: {a: P2, b: G2}, base_radius_a: 22.32 mm,
          base_radius_b: 43.46 mm, k: 3.1e8, c: 1030, backlash: $backlash, coupling: $coupling}
  mesh3: {type: gear_mesh, connect: {a: G3, b: P3}, base_radius_a: 37.59 mm,
          base_radius_b: 28.19 mm, k: 3.1e8, c: 860, backlash: $backlash, coupling: $coupling}
  mesh4: {type: gear_mesh, connect: {a: G4, b: P4}, base_radius_a: 32.89 mm,
          base_radius_b: 32.89 mm, k: 3.1e8, c: 860, backlash: $backlash, coupling: $coupling}
  mesh5: {type: gear_mesh, connect: {a: G5, b: P5}, base_radius_a: 29.36 mm,
          base_radius_b: 36.41 mm, k: 3.1e8, c: 860, backlash: $backlash, coupling: $coupling}
  final: {type: gear_mesh, connect: {a: FD1, b: FD2}, base_radius_a: 23.96 mm,
          base_radius_b: 95.85 mm, k: 4.3e8, c: 3000, backlash: 0.1 mm}

  # ---------------------------------------------------------------- oil and idle-gear drag
  oil:
    type: oil                                     # 75W-90 gear oil (LIT 6 typicals)
    nu_40: 100 cSt
    nu_100: 15 cSt
    rho_ref: 880 kg/m^3
    inputs: {temperature: $oil_temperature}
  housing: {type: ground}
  # needle roller and cage assemblies under the idle gears, splash lubrication:
  # f0 = 3 (LIT 3: 2-6 defensible), d_m ~ bore + needle diameter
  bear_G1: {type: bearing_drag, connect: {gear: G1, shaft: S1}, f0: 3, d_m: 45 mm, inputs: {nu: oil.nu}}
  bear_G2: {type: bearing_drag, connect: {gear: G2, shaft: S1}, f0: 3, d_m: 42 mm, inputs: {nu: oil.nu}}
  bear_P3: {type: bearing_drag, connect: {gear: P3, shaft: S2}, f0: 3, d_m: 35 mm, inputs: {nu: oil.nu}}
  bear_P4: {type: bearing_drag, connect: {gear: P4, shaft: S2}, f0: 3, d_m: 35 mm, inputs: {nu: oil.nu}}
  bear_P5: {type: bearing_drag, connect: {gear: P5, shaft: S3}, f0: 3, d_m: 32 mm, inputs: {nu: oil.nu}}
  # oil film between the 2nd gear and its shaft (Petroff, one journal film; the seed's eq. 11
  # is two films): film length 18 mm, radius 21 mm, radial clearance 50 um (our estimate)
  shear_G2: {type: oil_shear_drag, connect: {gear: G2, other: S1}, geometry: journal,
             L: 18 mm, R: 21 mm, j: 50 um, inputs: {eta: oil.eta}}
  # the 2nd wheel dips into the sump: immersion 20 mm, 1.8 L of oil (LIT 2 worked example)
  churn_G2: {type: churning_drag, connect: {gear: G2, housing: housing}, R: 46.25 mm,
             B: 18 mm, Z: 37, h_t: 5.6 mm, alpha: 20 deg, h: 20 mm, V0: 1.8e-3,
             inputs: {nu: oil.nu, rho: oil.rho}}

  # ---------------------------------------------------------------- final drive, wheels, car
  FD2: {type: inertia, J: 0.035 kg m^2}          # ring gear + differential (our estimate)
  halfshafts: {type: spring_damper, k: 1.2e4, c: 40, connect: {a: FD2, b: front_wheels}}
  # both half shafts in parallel 1.0e4-1.6e4 N m/rad (LIT 6); c: our estimate
  front_wheels: {type: inertia, J: 2.4 kg m^2}   # two driven wheels, 1.2 kg m^2 each (LIT 6)
  rear_wheels: {type: inertia, J: 2.2 kg m^2}    # two undriven wheels
  car: {type: mass, m: 1250 kg}                  # LIT 6: 1100-1500 kg
  body:
    type: vehicle
    connect: {body: car}
    C_D: 0.32
    A: 2.1 m^2
    L_a: 1.05 m          # CG to front axle (LIT 6 code example m = 1430 kg: 1.05 / 1.61)
    L_b: 1.55 m
    H: 0.55 m            # CG height (LIT 6: 0.5-0.6 m)
    tau_pitch: 0.1 s     # pitch/suspension lag of the load transfer (PHY 8), our estimate
  # LuGre tires, distributed patch (seed 1.6). Canudas 2002 identified set (LIT 1.4):
  # sigma0 181.54 1/m, sigma2 0.0018 s/m, mu_c 0.8, mu_s 1.55, v_s 6.57 m/s; sigma1 = 1 s/m as
  # in Chrono, not the 4.9487 of the CDC nominal set (PHY 7: its spike is unphysical).
  tire_front:
    type: lugre_tire
    connect: {wheel: front_wheels, vehicle: car}
    inputs: {normal_load: body.load_front}
    model: distributed
    N: 8
    load: parabolic
    r: 0.30 m
    sigma0: 181.54
    sigma1: 1.0
    sigma2: 0.0018
    mu_c: 0.8
    mu_s: 1.55
    v_s: 6.57
    L: 0.18 m
    f_rr: 0.012          # LIT 6: 0.010-0.015
  tire_rear:
    type: lugre_tire
    connect: {wheel: rear_wheels, vehicle: car}
    inputs: {normal_load: body.load_rear}
    model: distributed
    N: 8
    load: parabolic
    r: 0.30 m
    sigma0: 181.54
    sigma1: 1.0
    sigma2: 0.0018
    mu_c: 0.8
    mu_s: 1.55
    v_s: 6.57
    L: 0.18 m
    f_rr: 0.012

initial:
  # full clutch engagement at 1000 rpm; every body at the speed of steady rolling in gear
  steady: {body: flywheel, omega: 1000 rpm}

scenario: {t_end: 1.6 s, sample_rate: 10 kHz}
# rattle's default error control (rtol 1e-7, speeds relative, no contact step cap),
# chosen by the convergence study of the reference launch (benchmarks/convergence.py)
solver: {method: dopri5}

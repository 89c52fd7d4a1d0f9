# The reference launch with a dual-mass flywheel (models/reference_dmf.yaml) and a
# centrifugal pendulum absorber on the DMF's secondary mass (pendulum_absorber,
# docs/physics.md section 17): the absorber modern DMFs carry against rattle.
#
# Absorber values (our estimates of a passenger-car DMF absorber, no checked source): four
# pendulums of 0.2 kg whose paths are centred at R = 85 mm, tuned to order 2.05 (the firing
# order 2 of the four-cylinder, overtuned by 2.5 %: automotive absorbers are tuned a few
# percent above the order they act on, partly against the softening of large swings on a
# circular path; Nester, Haddow & Shaw, JSV 2004, on nearly identical absorbers), so their
# length is l = R / n_t^2 = 20.2 mm; travel +-45 deg about the path centre (an arc of
# +-16 mm), then a stiff stop (1e4 N m/rad). The pendulums swing with 1 % damping ratio of
# their own oscillation (c = 2 zeta m l^2 n_t Omega at 2000 rpm: 7.0e-4 N m s/rad).
#
# The secondary's inertia is the reference_dmf's 0.049 kg m^2 less the pendulums at rest,
# 4 x 0.2 kg x (85 + 20.2 mm)^2 = 0.0089 kg m^2: the carrier's J excludes the pendulums
# (the block adds their motion), so at rest the car has the same inertia as
# reference_dmf.yaml, which is this model without the absorber.
#
# reference_dmf.yaml's own notes:
# The reference launch (models/reference.yaml) with a dual-mass flywheel (DMF): the
# single-mass flywheel is split into a primary mass (engine side, it carries the arc-spring
# channel) and a secondary mass (clutch side) joined by the arc springs (arc_spring_damper,
# docs/physics.md, section "Dual-mass flywheel"). Everything else is the reference model.
#
# DMF values. Inertias: the published example in docs/sources.md section 6 (a GIF dry
# torsion damper product page: primary 0.108, secondary 0.049 kg m^2, total 0.157). Arc
# springs: two, first stage 5 N m/deg to 30 deg, second stage 20 N m/deg to 45 deg, then
# the springs block (k_stop). A soft first stage (passenger-car DMFs: a few to ~15 N m/deg,
# our reading, no checked source) puts the primary/secondary resonance between 8 Hz (J_1 on
# a secondary held by the driveline) and 15 Hz (free secondary), i.e. 250-440 rpm in the
# firing order 2: below idle, which is what a DMF is for (Fidlin & Seebacher, 8th LuK
# Symposium 2006, not checked here). Spring mass 0.3 kg each at r_s = 95 mm, channel
# r_c = 105 mm, mu = 0.1 (greased channel), basic friction 2 N m: our estimates; with them
# the sliding friction is 8.6 N m at 1000 rpm and 107 N m at 4000 rpm.
#
# The clutch disc keeps the reference's torsion damper, so that the study
# models/dmf_vs_smf_study.yaml compares the flywheels alone: with `dmf.coupling: locked`
# and primary.J = 0.071 kg m^2 this file is the reference model itself (one flywheel body
# of 0.071 + 0.049 = 0.12 kg m^2). Production DMF clutches often drop the disc damper.
#
# The reference's own notes:
# The seed's car (Wu & Wu 2016, Fig. 7): a front-wheel-drive passenger car with a two-shaft
# five-speed manual transmission, fully coupled, launched at wide-open throttle in 1st gear
# right after full clutch engagement (seed section 4.1).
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
name: reference_dmf_cpa
description: Reference launch with a dual-mass flywheel and a centrifugal pendulum absorber on its secondary

parameters:
  gear: 1                 # selected gear: the synchroniser of this gear is engaged
  oil_temperature: 80 degC  # sump temperature of a warm gearbox
  backlash: 0.09 mm       # every transmission pair (seed 4.2 range 0.06-0.12 mm)
  coupling: full          # full (default) or one_way: the seed's section 2 approximation
  J_G2: 6.5e-4 kg m^2     # seed 4.3 range 6.05e-4 .. 7.25e-4
  J_P3: 1.9e-4 kg m^2     # seed 4.3 range 1.35e-4 .. 2.55e-4

blocks:
  # ---------------------------------------------------------------- engine and clutch
  primary: {type: inertia, J: 0.108 kg m^2}      # DMF primary (LIT 6 DMF example)
  secondary: {type: inertia, J: 0.0401 kg m^2}   # DMF secondary + clutch cover (LIT 6)
                                                 # less the pendulums: 0.049 - 0.0089
  cpa:
    type: pendulum_absorber
    connect: {carrier: secondary}
    count: 4
    mass: 0.2 kg
    radius: 85 mm
    order: 2.05                                   # firing order 2, overtuned 2.5 %
    travel: 45 deg
    k_stop: 1.0e4
    c: 7.0e-4                                     # 1 % of critical at 2000 rpm
  dmf:
    type: arc_spring_damper
    connect: {primary: primary, secondary: secondary}
    drive_stages: [[30 deg, 286.5], [45 deg, 1146]]   # 5 and 20 N m/deg
    k_stop: 2.0e4
    mu: 0.1
    spring_mass: 0.3 kg
    spring_radius: 95 mm
    channel_radius: 105 mm
    springs: 2
    base_friction: 2.0
    coupling: arc_springs
  engine:
    type: engine
    connect: {flange: primary}
    mode: full_load
    # 1.6 L naturally aspirated four-cylinder full-load curve (our estimate of a typical curve)
    full_load: [[800 rpm, 105], [1500 rpm, 125], [2500 rpm, 140], [3500 rpm, 150],
                [4500 rpm, 152], [5500 rpm, 140], [6500 rpm, 120]]
    inputs: {throttle: 1.0}                       # wide-open throttle
    cylinders: 4
    orders: [2, 4, 6]                             # firing orders of an in-line four (LIT 6)
    # |gas - inertia| amplitudes (N m): gas 2nd order ~ 1.1 x mean torque at full load, 4th
    # ~ 0.3 x, 6th ~ 0.1 x 2nd (LIT 6); 2nd-order inertia torque 2 m_rec r^2 omega^2 with
    # m_rec = 0.5 kg, r = 43 mm (LIT 6) opposes the gas part and dominates above ~3000 rpm.
    amplitude_table: [[800 rpm, 110, 35, 11], [1500 rpm, 110, 38, 12],
                      [2000 rpm, 80, 40, 13], [2500 rpm, 40, 41, 14],
                      [3000 rpm, 15, 43, 14], [3500 rpm, 80, 44, 15],
                      [4000 rpm, 160, 45, 15]]
  hub: {type: inertia, J: 2.5e-3 kg m^2}         # clutch disc hub (LIT 6: 0.002-0.01)
  clutch:
    type: clutch_damper
    connect: {a: secondary, b: hub}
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
  steady: {body: primary, omega: 1000 rpm}

scenario: {t_end: 1.6 s, sample_rate: 10 kHz}
# rattle's default error control (rtol 1e-7, speeds relative, no contact step cap),
# chosen by the convergence study of the reference launch (benchmarks/convergence.py)
solver: {method: dopri5}

# P2 hybrid at 40 km/h in 3rd on the machine, the engine started by closing the clutch K0
#
# A P2 parallel hybrid: the engine's flywheel, the separation clutch K0 (an ideal Coulomb
# clutch: exact stick and slip), the electric machine's rotor on the gearbox input shaft,
# a two-shaft gearbox in 3rd (the 3rd-gear pair and an idling 2nd-gear wheel), the final
# drive, the half shafts and the driven wheels rolling with the car. The car cruises on the
# machine alone; the engine stands still. From 0.05 s K0 is clamped (a 50 ms ramp of its
# clamp force) and drags the engine up against its motoring friction and compression; the
# machine adds the clutch's kinetic torque to its command along the same ramp (the hybrid
# controller's feedforward of its clutch torque estimate) so that the car keeps its speed. K0 locks when
# the engine reaches the input shaft's speed (0.371 s predicted for the model without the
# compression pulses: tests/system/test_p2_hybrid.py); the controller then withdraws the
# compensation (a 5 ms ramp from 0.385 s) and the machine motors the engine
# with the car. The engine's first firings are not modelled: after the lock it is a
# motored engine.
#
# Values are our estimates for a compact P2 hybrid of 1.5 t, in the ranges of
# docs/sources.md (LIT 6: drivelines, inertias, shafts) and of the shipped reference car
# (models/reference.yaml: the 3rd-gear, 2nd-gear and final-drive geometry, mesh stiffness,
# backlash); each is marked where it comes from.
rattle: 1
name: p2_hybrid_engine_start
description: P2 hybrid in 3rd at 40 km/h on the machine, engine start through the clutch K0

parameters:
  backlash: 0.09 mm       # every transmission pair, as models/reference.yaml
  compression: 40 N m     # the engine's 2nd-order compression torque while motored

blocks:
  housing: {type: ground}
  # ---------------------------------------------------------------- engine (stopped)
  # crank, flywheel and the DMF's two masses taken as one body (LIT 6: flywheel 0.08-0.20
  # plus the crank train; our estimate)
  flywheel: {type: inertia, J: 0.14 kg m^2}
  # motoring friction of a warm 1.6 L four: FMEP about 2 bar at cranking speeds,
  # V_d FMEP / (4 pi) = 25 N m (LIT 6 FMEP ranges; our estimate), as exact Coulomb
  # friction that holds the crank at rest below it: an ideal clutch to the housing
  crank_friction:
    type: ideal_clutch
    connect: {a: flywheel, b: housing}
    normal_force: 250 N
    R_eff: 0.1 m
    n_surfaces: 1
    mu_k: 1.0            # mu_k F_n R_eff n = 25 N m
  # compression of the closed-throttle cylinders while motored: the 2nd order of an in-line
  # four, -A sin(2 theta) (phase pi/2), so that the crank rests in a stable compression
  # equilibrium at theta = 0; A about a third of the full-load gas 2nd order of
  # models/reference.yaml (110 N m): our estimate for a throttled motored engine
  compression_torque:
    type: engine
    connect: {flange: flywheel}
    mode: constant
    torque: 0 N m
    inputs: {throttle: 0.0}   # no fuel: the mean torque is 0
    cylinders: 4
    orders: [2]
    amplitudes: [$compression]
    phases: [1.5707963267948966]
  # ---------------------------------------------------------------- separation clutch K0
  # wet multi-plate K0: 6 surfaces at R_eff 75 mm, mu_k 0.12 (wet paper lining, LIT 6:
  # 0.10-0.14), mu_s 0.13; full clamp 2222 N gives T_k = 120 N m, T_s = 130 N m
  k0_clamp: {type: signal_table, table: [[0, 0], [0.05 s, 0], [0.10 s, 1], [3 s, 1]]}
  K0:
    type: ideal_clutch
    connect: {a: rotor, b: flywheel}
    inputs: {engagement: k0_clamp.value}
    normal_force: 2222.2222222222 N
    R_eff: 0.075 m
    n_surfaces: 6
    mu_k: 0.12
    mu_s: 0.13
  # ---------------------------------------------------------------- electric machine (P2)
  # the controller's command as a fraction of T_max (a feedforward of the clutch torque
  # estimate): the road load at 40 km/h (12.68 N m at the input shaft: rolling 0.012 x
  # 1500 kg x g and the aerodynamic drag at 11.11 m/s, through 3rd and the final drive),
  # plus K0's kinetic torque along its clamp ramp (120 N m at full clamp: +0.6), until
  # 0.385 s, a few ms after the lock (0.371 s predicted without the compression pulses,
  # 0.384 s with them): the controller sees the lock; from there, within 5 ms, the road
  # load plus the engine's friction (25 N m: +0.125), which the machine now motors
  command:
    type: signal_table
    table: [[0, 0.0634009], [0.05 s, 0.0634009], [0.10 s, 0.6634009], [0.385 s, 0.6634009],
            [0.390 s, 0.1884009], [3 s, 0.1884009]]
  rotor: {type: inertia, J: 0.035 kg m^2}        # P2 disc machine rotor + K0 outer carrier
  motor:
    type: electric_machine
    connect: {flange: rotor}
    inputs: {fraction: command.value}
    T_max: 200 N m        # peak torque; base speed P_max / T_max = 300 rad/s (2865 rpm)
    P_max: 60 kW          # a 60 kW P2 module (our estimate)
    tau: 2 ms             # current loop seen at the shaft
    efficiency: 0.93
  # ---------------------------------------------------------------- gearbox (3rd engaged)
  in_shaft: {type: spring_damper, sections: [[25 mm, 0, 150 mm]], c: 1.0,
             connect: {a: rotor, b: pinions}}  # steel, as models/reference.yaml in_0
  pinions: {type: inertia, J: 6.4e-4 kg m^2}     # 2nd pinion (z 19) + 3rd pinion (z 24) on the shaft
  # 3rd gear fixed (the synchroniser's merge of models/reference.yaml): pinion z 24 on the
  # input shaft, wheel z 32 on the output shaft (1.333)
  mesh3: {type: gear_mesh, connect: {a: pinions, b: output}, base_radius_a: 28.19 mm,
          base_radius_b: 37.59 mm, k: 3.1e8, c: 860, backlash: $backlash}
  # the 2nd-gear wheel (z 37) idles on the output shaft, driven by its pinion (z 19)
  mesh2: {type: gear_mesh, connect: {a: pinions, b: G2}, base_radius_a: 22.32 mm,
          base_radius_b: 43.46 mm, k: 3.1e8, c: 1030, backlash: $backlash}
  G2: {type: inertia, J: 6.5e-4 kg m^2}          # models/reference.yaml J_G2
  # the idle wheel's needle bearing and oil film as a viscous drag to its shaft (our
  # estimate: 0.02 N m at 100 rad/s of slip, LIT 6 idle-gear drags 0.02-0.07 N m)
  bear_G2: {type: spring_damper, k: 0, c: 2.0e-4, connect: {a: G2, b: output}}
  output: {type: inertia, J: 2.3e-3 kg m^2}      # 3rd wheel + 1/2 hub + final pinion (reference's G3, S1, FD1)
  final: {type: gear_mesh, connect: {a: output, b: FD2}, base_radius_a: 23.96 mm,
          base_radius_b: 95.85 mm, k: 4.3e8, c: 3000, backlash: 0.1 mm}  # 17/68 (4.00)
  FD2: {type: inertia, J: 0.035 kg m^2}          # ring gear + differential, as the reference
  halfshafts: {type: spring_damper, k: 1.2e4, c: 40, connect: {a: FD2, b: front_wheels}}
  # both half shafts in parallel (LIT 6: 1.0e4-1.6e4 N m/rad), as models/reference.yaml
  # ---------------------------------------------------------------- wheels and car
  front_wheels: {type: inertia, J: 2.4 kg m^2}   # two driven wheels (LIT 6)
  rear_wheels: {type: inertia, J: 2.2 kg m^2}
  # wheels rolling without slip (no tyre model: the slip of a cruising tyre is below 1e-3)
  front_roll: {type: rolling, r: 0.30 m, connect: {wheel: front_wheels, body: car}}
  rear_roll: {type: rolling, r: 0.30 m, connect: {wheel: rear_wheels, body: car}}
  car: {type: mass, m: 1500 kg}                  # a compact hybrid (LIT 6: 1100-1500 kg + battery)
  body: {type: vehicle, connect: {body: car}, m: 1500 kg, C_D: 0.30, A: 2.2 m^2,
         L_a: 1.05 m, L_b: 1.55 m}
  rolling_resistance: {type: road_load, connect: {body: car}, f_r: 0.012, m: 1500 kg}

initial:
  # the car at 40 km/h in 3rd (the input shaft at 197.6 rad/s, 1887 rpm), the engine at rest
  # (rattle modes --at and rattle campbell --speed take the input shaft's speed)
  steady: {body: rotor, omega: 197.5689943 rad/s}
  flywheel: {omega: 0}
  body: {v_f: 11.1111111111 m/s}
  motor: {T_air: 12.68018 N m}          # the machine already gives the road-load torque
  # every shaft and loaded mesh at its static deflection under the road load (the wheels at
  # theta 0): the half shafts 67.64 N m / 1.2e4, the final drive 705.7 N and the 3rd gear
  # 449.8 N on their drive flanks (X = b/2 + F/k), the input shaft 12.68 N m / 2.065e4
  # (its steel section, as the solver's own); the idle 2nd wheel in the middle of its
  # backlash, at its pinion's speed (19/37 of the input shaft's: the spread of the steady
  # speeds would take its shaft's through the bearing drag). So the run starts in steady
  # cruise, without the settling of a kinematic start
  FD2: {theta: 5.636722e-3}
  output: {theta: 2.470455e-2}
  pinions: {theta: 3.459010e-2}
  rotor: {theta: 3.520416e-2}
  G2: {theta: 1.776464e-2, omega: 101.46640 rad/s}

scenario: {t_end: 0.6 s, sample_rate: 10 kHz}

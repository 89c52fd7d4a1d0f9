# Tip-in / tip-out of an electric car with a single-speed reducer: a permanent-magnet
# machine drives a two-stage helical reducer (both stages with backlash), an open
# differential and two half shafts to the front wheels, each on its own LuGre tyre. The car
# cruises at 30 km/h (the machine at 2550 rpm) on the road-load torque; the driver asks
# for 300 N m within 50 ms (tip-in: the machine gives its 250 N m peak, below its base
# speed), holds it, then lifts into light regeneration, -30 N m (tip-out): the torque reverses, the reducer's meshes and
# the differential cross their backlash to the coast flank (clunk) and the surge mode rings.
# The machine's torque ripple (electrical orders 6 and 12 of a 4-pole-pair machine: orders
# 24 and 48 of the rotor) excites the reducer throughout.
#
# Values are our estimates for a compact electric car of 1.7 t with a 100 kW machine, in the
# ranges of docs/sources.md (LIT 6: drivelines, half shafts) and docs/physics.md sections 18-20;
# each is marked where it comes from. tests/system/test_ev_reducer.py checks what has a
# closed form: the kinematics (reducer ratio, differential mean), the envelope during the
# tip-in, the ripple's frequencies, the clunk's flank change and the energy ledger.
rattle: 1
name: ev_reducer_tip_in_out
description: Electric car, single-speed reducer, 30 km/h, tip-in to 300 N m, tip-out to -30 N m

parameters:
  backlash_1: 60 um       # stage 1 (motor pinion), circumferential at the base circle
  backlash_2: 80 um       # stage 2 (final drive)

blocks:
  housing: {type: ground}
  # ---------------------------------------------------------------- driver and machine
  # torque command of the driver's pedal as a fraction of T_max = 250 N m: road load
  # (7 N m), tip-in (asks 300 N m: 1.2), regenerative tip-out (-30 N m: -0.12)
  pedal: {type: signal_table, table: [[0, 0.028], [0.2 s, 0.028], [0.25 s, 1.2],
                                      [0.7 s, 1.2], [0.75 s, -0.12], [3 s, -0.12]]}
  rotor: {type: inertia, J: 0.04 kg m^2}         # 100 kW PMSM rotor (our estimate: 0.03-0.05)
  motor:
    type: electric_machine
    connect: {flange: rotor}
    inputs: {fraction: pedal.value}
    T_max: 250 N m        # peak torque; base speed P_max / T_max = 400 rad/s (3820 rpm)
    P_max: 100 kW
    tau: 2 ms             # current loop seen at the shaft (REFERENCE: a few ms)
    efficiency: 0.93
    pole_pairs: 4
    ripple_orders: [6, 12]            # electrical orders: rotor orders 24 and 48
    ripple_amplitudes: [0.02, 0.005]  # a few percent of the torque
  # ---------------------------------------------------------------- reducer
  motor_shaft: {type: spring_damper, k: 3.0e4, c: 2.0, connect: {a: rotor, b: pinion1}}
  pinion1: {type: inertia, J: 2.0e-4 kg m^2}
  stage1:
    type: gear_mesh
    connect: {a: pinion1, b: countershaft}
    base_radius_a: 20 mm  # ratio 2.9
    base_radius_b: 58 mm
    k: 3.0e8 N/m
    c: 1500 N s/m
    backlash: $backlash_1
  countershaft: {type: inertia, J: 4.0e-3 kg m^2}  # stage-1 wheel + stage-2 pinion, one body
  stage2:
    type: gear_mesh
    connect: {a: countershaft, b: crown}
    base_radius_a: 22 mm  # ratio 3.318: 9.62 overall
    base_radius_b: 73 mm
    k: 4.0e8 N/m
    c: 2000 N s/m
    backlash: $backlash_2
  crown: {type: inertia, J: 0.03 kg m^2}         # crown wheel + differential case
  bearings: {type: spring_damper, k: 0, c: 2.0e-4, connect: {a: countershaft, b: housing}}
  # ---------------------------------------------------------------- differential, half shafts
  diff:
    type: open_differential
    connect: {carrier: crown, left: side_l, right: side_r}
    k: 5.0e5 N m/rad      # spider meshes referred to the carrier (our estimate)
    c: 50
    backlash: 1 mrad      # about 0.03 mm at the spider's 30 mm pitch radius
  side_l: {type: inertia, J: 2.0e-3 kg m^2}
  side_r: {type: inertia, J: 2.0e-3 kg m^2}
  halfshaft_l: {type: spring_damper, k: 5.2e3, c: 20, connect: {a: side_l, b: wheel_l}}
  halfshaft_r: {type: spring_damper, k: 5.2e3, c: 20, connect: {a: side_r, b: wheel_r}}
  # one 25 mm x 0.6 m steel shaft each: 5.2e3 N m/rad (LIT 6); c: our estimate
  wheel_l: {type: inertia, J: 1.2 kg m^2}        # LIT 6: 1.2 kg m^2 per driven wheel
  wheel_r: {type: inertia, J: 1.2 kg m^2}
  # ---------------------------------------------------------------- tyres and car
  # LuGre, distributed patch, Canudas 2002 set as in models/reference.yaml; each front
  # tyre carries half the static front-axle load, 56 % of 1700 kg (held constant)
  tire_l:
    type: lugre_tire
    connect: {wheel: wheel_l, vehicle: car}
    inputs: {normal_load: 4670}
    model: distributed
    N: 6
    r: 0.30 m
    sigma0: 181.54
    sigma1: 1.0
    sigma2: 0.0018
    mu_c: 0.8
    mu_s: 1.55
    v_s: 6.57
    L: 0.18 m
    f_rr: 0.012
  tire_r:
    type: lugre_tire
    connect: {wheel: wheel_r, vehicle: car}
    inputs: {normal_load: 4670}
    model: distributed
    N: 6
    r: 0.30 m
    sigma0: 181.54
    sigma1: 1.0
    sigma2: 0.0018
    mu_c: 0.8
    mu_s: 1.55
    v_s: 6.57
    L: 0.18 m
    f_rr: 0.012
  rear_wheels: {type: inertia, J: 2.2 kg m^2}    # the undriven axle, rolling with the car
  rear_roll: {type: rolling, r: 0.30 m, connect: {wheel: rear_wheels, body: car}}
  car: {type: mass, m: 1700 kg}
  body: {type: vehicle, connect: {body: car}, C_D: 0.28, A: 2.3 m^2, L_a: 1.1 m, L_b: 1.6 m}
  rear_rolling: {type: road_load, connect: {body: car}, f_r: 0.012, m: 748 kg}  # 44 % on the rear

initial:
  # every body at its kinematic speed: the machine at 2550 rpm is the car at 29.97 km/h
  # (rattle modes --at and rattle campbell --speed then take the machine's speed, and the
  # ripple's orders 24 and 48 are orders of it)
  steady: {body: rotor, omega: 2550 rpm}
  body: {v_f: 8.325 m/s}
  motor: {T_air: 7 N m}                 # the machine already gives the road-load torque

scenario: {t_end: 1.2 s, sample_rate: 10 kHz}

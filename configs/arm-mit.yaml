# yaml-language-server: $schema=config.schema.json
# The paper's experiment on two MIT mini-cheetah actuators, simulated actuators on an in-process CAN bus
#
# Moreno & Kelly 2002, section 3, as in arm.yaml: the CICESE arm traces a circle of radius
# 0.2 m about (0.318, 0.318) m at 0.1 m/s from x(0) = (0.636, 0), with either controller; the
# plant has Coulomb friction, which the controllers do not compensate. The drives are two MIT
# mini-cheetah actuators in pure torque control (kp = kd = 0, the torque as feed-forward): each
# cycle starts with a command to each actuator, whose reply carries its position (README, "MIT
# mini-cheetah protocol").
#
#   vfc-hil run --config arm-mit [--controller two_loop] [--lockstep]
#   vfc-hil simulate --config arm-mit      (the same loop offline: equal to --lockstep)
#   on vcan0, the actuators in their own process: both with --set bus.interface=socketcan
#   --set bus.channel=vcan0 --set simulator.embedded=false, firmware-sim --config arm-mit first
#
# The arm: the CICESE arm itself, direct drive as in the paper (no reducer: gear ratio 1), so
# that the experiment is the paper's and its figures compare with arm.yaml's. Its run peaks at
# about 46 N m at the shoulder and 4 N m at the elbow: a CubeMars AK10-9 at the shoulder (MIT
# torque range +-65 N m; 48 N m peak by its datasheet) and an AK80-9 at the elbow (+-18 N m).
# The torque limits are the actuators' ranges at most (limits below): 65 and 15 N m. A scaled
# arm would change the dynamics the paper's figures are about; a reducer would change them too
# (its reflected inertia and friction), and would shrink the joint's readable range (the
# position range divided by the ratio).
#
# The position range. Every preset packs the position over +-12.5 rad in 16 bits: 0.38 mrad a
# count, so that the Euler velocity at 400 Hz moves in steps of 0.15 rad/s against joint speeds
# of about 0.3 rad/s. The joints never leave +-170 deg (limits.joint_deg), so the range is
# narrowed to +-pi rad: 0.096 mrad a count, steps of 0.038 rad/s, and the contouring error stays
# that of the friction the controllers do not compensate (the band in the tests, 3-6 mm, as over
# CiA 402). The range is the actuator firmware's: Katz's motorcontrol sets it in its setup menu
# (P_MAX); an actuator whose firmware fixes +-12.5 rad (CubeMars' stock AK firmware) needs
# --set mit.ranges.p_min=null --set mit.ranges.p_max=null, and then its peak |e_C| is larger
# (README, "MIT mini-cheetah protocol", measured).
#
# Each actuator must be configured to match: motor ids 1 and 2, master id 0, these ranges, a
# CAN timeout (Katz's CAN_TIMEOUT) of 4000 cycles of 25 us (0.1 s).
#
# Every key is documented in vfc_hil/defaults.yaml; keys left out take those defaults.
arm:
  name: cicese
  preset: cicese

field:
  kind: circle
  center_m: [0.318, 0.318]
  radius_m: 0.2
  speed_mps: 0.1
  blend_width_m: 0.02
  direction: ccw

controller:
  kind: inverse_dynamics
  friction_compensation: viscous
  inverse_dynamics:
    kp: [2000, 2000]
    kv: [20, 20]
  two_loop:
    kp: [250, 250]
    kv: [30, 30]
    k: [25, 25]

loop:
  period_s: 0.0025
  clock: realtime

bus:
  interface: vfc-inproc
  channel: vfc-hil

drives:
  protocol: mit
  node_ids: [1, 2]

mit:
  preset: [ak10_9, ak80_9]
  ranges:
    p_min: [-3.14159265, -3.14159265]
    p_max: [3.14159265, 3.14159265]
  gear_ratio: [1, 1]
  direction: [1, -1]         # the elbow's actuator is mounted facing the other way
  can_timeout_s: 0.1

simulator:
  embedded: true

plant:
  coulomb_friction: true
  initial_q_deg: [45, 90]
  substeps: 4
  actuation_delay_cycles: 1

limits:
  torque_nm: [65, 15]
  # The paper's circle keeps the tip in x1 0.12..0.64 m, x2 0.00..0.52 m: a box 0.1 m around it.
  workspace_m: [[0.0, 0.75], [-0.1, 0.65]]

run:
  duration_s: 20
  steady_state_from_s: 5      # settled by 3 s; one whole lap (12.7 s) fits before 20 s
  settle_band_m: 0.005

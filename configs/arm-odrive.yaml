# yaml-language-server: $schema=config.schema.json
# The paper's experiment on two ODrive axes over CANSimple, simulated axes on an in-process CAN bus
#
# Moreno & Kelly 2002, section 3, as in arm.yaml: the CICESE arm traces a circle of radius
# 0.2 m about (0.318, 0.318) m at 0.1 m/s from x(0) = (0.636, 0), with either controller; the
# plant has Coulomb friction, which the controllers do not compensate (about 4 mm of steady-state
# contouring error). The drives are two ODrive axes (firmware 0.6, CANSimple) in torque control,
# input mode passthrough: each cycle the service asks both for their encoder estimates by remote
# frame and sends each its motor torque (README, "ODrive CANSimple").
#
#   vfc-hil run --config arm-odrive [--controller two_loop] [--lockstep]
#   vfc-hil simulate --config arm-odrive      (the same loop offline: equal to --lockstep)
#   on vcan0, the axes in their own process: both with --set bus.interface=socketcan
#   --set bus.channel=vcan0 --set simulator.embedded=false, firmware-sim --config arm-odrive first
#
# Gearing. The CICESE arm is direct drive and its experiment peaks at about 46 N m at the
# shoulder and 4 N m at the elbow (limits 150 and 15 N m). Direct drive on ODrive motors would
# take motors far larger than the hobby and small industrial BLDC motors ODrives drive (a few
# N m peak). A 20:1 reducer at the shoulder brings 46 N m to 2.3 N m of motor torque (the 150 N
# m limit to 7.5), a 5:1 at the elbow 4 N m to 0.8 N m (15 to 3): within the peak torque of
# common 5065- to 6374-size motors on an ODrive Pro or S1, with the joint speeds of the task
# (below 2 rad/s) at most 40 rad/s, 6.4 turns/s, at the motor. The gearbox is ideal here: its
# reflected rotor inertia and friction would be identified with the arm (arm section). The
# elbow's motor is mounted facing the other way (direction -1). The positions travel in motor
# turns (float32): 2.5 turns at the shoulder's 45 deg, a step of 2^-22 turn, 0.075 urad at the
# joint, finer than arm.yaml's encoders (6.1 urad).
#
# Each axis must be configured to match: node ids 1 and 2, torque control, watchdog enabled
# with watchdog_timeout 0.1 s, heartbeat_msg_rate_ms 100. Their cyclic estimates (the firmware's
# default encoder_msg_rate_ms, 10) start-up turns off over RxSdo: encoder_msg_rate_endpoint is
# the id of axis0.config.can.encoder_msg_rate_ms in the firmware's flat_endpoints.json (here the
# simulated firmware's, simulator.odrive_encoder_msg_rate_endpoint; set your axes' own, or 0 with
# encoder_msg_rate_ms 0 saved in each axis).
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
  protocol: odrive
  node_ids: [1, 2]
  heartbeat_timeout_ms: 300

odrive:
  gear_ratio: [20, 5]
  direction: [1, -1]
  watchdog_timeout_s: 0.1
  heartbeat_period_ms: 100
  encoder_msg_rate_endpoint: 250

simulator:
  embedded: true

plant:
  coulomb_friction: true
  initial_q_deg: [45, 90]
  substeps: 4
  actuation_delay_cycles: 1

limits:
  torque_nm: [150, 15]
  # The paper's circle keeps the tip in x1 0.12..0.64 m, x2 0.00..0.52 m: a box 0.1 m around it.
  workspace_m: [[0.0, 0.75], [-0.1, 0.65]]

run:
  duration_s: 20
  steady_state_from_s: 5      # settled by 3 s; one whole lap (12.7 s) fits before 20 s
  settle_band_m: 0.005

# yaml-language-server: $schema=config.schema.json
# arm-mit.yaml with the stock actuator firmware's ranges (position +-12.5 rad), not narrowed
#
# The same experiment, arm and actuators as arm-mit.yaml (a CubeMars AK10-9 at the shoulder, an
# AK80-9 at the elbow, direct drive), with every range the preset's: the position packed over
# +-12.5 rad in 16 bits, as CubeMars' stock AK firmware fixes it (it has no P_MAX setting):
# 0.38 mrad a count, so that the Euler velocity at 400 Hz moves in steps of 0.15 rad/s against
# joint speeds of about 0.3 rad/s. arm-mit.yaml narrows the range to +-pi, which Katz's
# motorcontrol firmware allows (its setup menu); use this one for actuators whose firmware does
# not. The contouring error's peak stays in the band friction puts it in; what the coarser
# position costs is torque chatter (README, "MIT mini-cheetah protocol", measured).
#
#   vfc-hil run --config arm-mit-stock [--controller two_loop] [--lockstep]
#   vfc-hil simulate --config arm-mit-stock      (the same loop offline: equal to --lockstep)
#
# Each actuator must be configured to match: motor ids 1 and 2, master id 0, a CAN timeout of
# 4000 cycles of 25 us (0.1 s).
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
  preset: [ak10_9, ak80_9]    # their ranges as stock firmware fixes them: position +-12.5 rad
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

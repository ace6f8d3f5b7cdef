# yaml-language-server: $schema=config.schema.json
# The paper's experiment, CICESE arm, simulated arm embedded on an in-process CAN bus
#
# Moreno & Kelly 2002, section 3, on the CICESE direct-drive arm: trace a circle of radius
# 0.2 m about (0.318, 0.318) m at 0.1 m/s, starting at x(0) = (0.636, 0). The simulated plant
# has Coulomb friction; the controller compensates viscous friction only, as on the real arm,
# which leaves a steady-state contouring error of about 4 mm.
#
#   vfc-hil run --config arm.yaml [--controller two_loop] [--lockstep]
#   vfc-hil simulate --config arm.yaml        (the same loop offline, no bus)
#
# `run` drives two CiA 402 drives over CAN in real time at 400 Hz; here they are the simulated
# arm, embedded in the service on an in-process bus. On the bench, change only the bus section
# (e.g. interface: socketcan, channel: can0) and set simulator.embedded: false.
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
  node_ids: [1, 2]

cia402:
  rated_torque_nm: [50, 5]

simulator:
  embedded: true

plant:
  coulomb_friction: true
  encoder_counts_per_rev: [1024000, 655360]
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

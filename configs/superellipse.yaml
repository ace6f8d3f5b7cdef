# yaml-language-server: $schema=config.schema.json
# The paper's task on a rounded rectangle (superellipse), slowing in its corners
#
# |x/a|^4 + |y/b|^4 = 1 with a = 0.2, b = 0.14 m about (0.318, 0.318) m: straight-ish sides
# (no curvature at their midpoints) and corners of 63 mm radius. The tip goes at 0.15 m/s on
# the sides and slows in the corners so that its acceleration stays within field.max_accel_mps2
# (centripetal V^2 kappa and tangential dV/dt). Plant and controller as in arm.yaml.
#
#   vfc-hil simulate --config superellipse.yaml [--controller two_loop]
#   vfc-hil run --config superellipse.yaml [--lockstep]
#
# Every key is documented in vfc_hil/defaults.yaml; keys left out take those defaults.
arm:
  name: cicese-superellipse
  preset: cicese

field:
  kind: superellipse
  center_m: [0.318, 0.318]
  semi_axes_m: [0.2, 0.14]
  exponent: 4
  rotation_deg: 0
  speed_mps: 0.15
  blend_width_m: 0.02
  direction: ccw
  max_accel_mps2: 0.2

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
  # The paper's workspace box (arm.yaml): the contour and the approach from x(0) fit inside.
  workspace_m: [[0.0, 0.75], [-0.1, 0.65]]

run:
  duration_s: 20
  steady_state_from_s: 5      # settled by 3 s; one whole lap (12.7 s) fits before 20 s
  settle_band_m: 0.005

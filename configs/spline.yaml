# yaml-language-server: $schema=config.schema.json
# The paper's task on a closed spline through 9 waypoints, CICESE arm
#
# The periodic cubic spline (C2) through the waypoints below, in order: a three-lobed contour
# with concave stretches between the lobes (tightest bend 55 mm), at 0.1 m/s. The waypoints may
# instead be a CSV file of x1, x2 lines (field.waypoints_file, relative to this file). Plant and
# controller as in arm.yaml.
#
#   vfc-hil simulate --config spline.yaml [--controller two_loop]
#   vfc-hil run --config spline.yaml [--lockstep]
#
# Every key is documented in vfc_hil/defaults.yaml; keys left out take those defaults.
arm:
  name: cicese-spline
  preset: cicese

field:
  kind: spline
  waypoints_m:
    - [0.513, 0.367]
    - [0.403, 0.424]
    - [0.307, 0.491]
    - [0.189, 0.440]
    - [0.195, 0.317]
    - [0.184, 0.199]
    - [0.287, 0.123]
    - [0.392, 0.190]
    - [0.499, 0.239]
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
  # The paper's workspace box (arm.yaml): the contour and the approach from x(0) fit inside.
  workspace_m: [[0.0, 0.75], [-0.1, 0.65]]

run:
  duration_s: 20
  steady_state_from_s: 5      # settled by 3 s; one whole lap (12.7 s) fits before 20 s
  settle_band_m: 0.005

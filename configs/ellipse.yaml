# yaml-language-server: $schema=config.schema.json
# The paper's task on an ellipse turned 30 degrees, CICESE arm on an in-process CAN bus
#
# The paper's task with an ellipse for the circle: semi-axes 0.22 and 0.12 m about (0.318, 0.318)
# m, turned 30 degrees, at 0.1 m/s, with the plant and the controller of arm.yaml (Coulomb friction
# not compensated). The field is the circle's blend about the ellipse's closest point
# (docs/model.md, Contours); its tightest bend (radius b^2/a = 65 mm) is at the ends of the long
# axis.
#
#   vfc-hil simulate --config ellipse.yaml [--controller two_loop]
#   vfc-hil run --config ellipse.yaml [--lockstep]
#
# Every key is documented in vfc_hil/defaults.yaml; keys left out take those defaults.
arm:
  name: cicese-ellipse
  preset: cicese

field:
  kind: ellipse
  center_m: [0.318, 0.318]
  semi_axes_m: [0.22, 0.12]
  rotation_deg: 30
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

# yaml-language-server: $schema=config.schema.json
# The paper's experiment with a momentum observer compensating friction, the level not told
#
# configs/arm.yaml (the CICESE arm, the paper's circle, the plant with Coulomb friction) with
# controller.friction_compensation: observer. A generalized-momentum observer estimates the
# torque the model leaves out (here the Coulomb friction; any model error too) and the
# controller adds it (estimates.csv, friction_estimates.png): the steady-state peak contouring
# error falls from about 4.3 mm to about 1.5 mm; the adaptive law (arm-adaptive.yaml) does
# better on this plant, whose only unmodelled torque is Coulomb friction (docs/model.md).
#
#   vfc-hil simulate --config arm-observer.yaml [--controller two_loop]
#   vfc-hil run --config arm-observer.yaml --lockstep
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
  friction_compensation: observer
  inverse_dynamics:
    kp: [2000, 2000]
    kv: [20, 20]
  two_loop:
    kp: [250, 250]
    kv: [30, 30]
    k: [25, 25]
  observer:
    bandwidth_rad_s: [50, 50]
    delay_cycles: 1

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

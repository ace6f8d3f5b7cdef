# yaml-language-server: $schema=config.schema.json
# The paper's experiment with passive velocity field control and a momentum observer
#
# configs/arm.yaml (the CICESE arm, the paper's circle, the plant with Coulomb friction) with
# controller.kind: passive (Li & Horowitz: a fictitious flywheel holds the augmented field's
# kinetic energy, the coupling does no work) and controller.friction_compensation: observer (the
# generalized-momentum observer of arm-observer.yaml adds its estimate of the friction, never told
# the level). The tip follows the field at its speed, the peak contouring error about 1.3 mm
# (estimates.csv: d_hat and the flywheel; friction_estimates.png, flywheel.png; docs/model.md,
# Passive velocity field control).
#
#   vfc-hil simulate --config arm-passive-observer.yaml
#   vfc-hil run --config arm-passive-observer.yaml --lockstep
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
  kind: passive
  friction_compensation: observer
  observer:
    bandwidth_rad_s: [50, 50]
    delay_cycles: 1
  passive:
    gamma: 0.04
    energy_j: 2000
    flywheel_inertia_kgm2: 1.0
    speed_scale: 1.0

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

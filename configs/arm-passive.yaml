# yaml-language-server: $schema=config.schema.json
# The paper's experiment with passive velocity field control (Li & Horowitz), viscous compensation
#
# configs/arm.yaml (the CICESE arm, the paper's circle, the plant with Coulomb friction) with
# controller.kind: passive. The arm is coupled to a fictitious flywheel that holds the augmented
# field's kinetic energy (controller.passive.energy_j); the coupling does no work, so the closed
# loop is passive (flywheel.png draws the flywheel and the energy). With only the viscous term
# compensated, nothing integrates: Coulomb friction holds the arm at about 0.06 m/s (between
# 0.048 and 0.118 m/s), and a lap takes about 20 s, so this runs 30 s to
# hold one whole lap from 5 s (peak contouring error about 11 mm). With the momentum observer
# (arm-passive-observer.yaml) it follows the field (docs/model.md, Passive velocity field control).
#
#   vfc-hil simulate --config arm-passive.yaml
#   vfc-hil run --config arm-passive.yaml --lockstep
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
  friction_compensation: viscous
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
  duration_s: 30
  steady_state_from_s: 5      # the arm slowed by friction: one whole lap (about 20 s) fits by 30 s
  settle_band_m: 0.005

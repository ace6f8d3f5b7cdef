# yaml-language-server: $schema=config.schema.json
# The paper's experiment with an ideal plant: no Coulomb friction, the controller's model
#
# The plant is exactly the controller's model, without Coulomb friction. The contouring error
# then falls to a few hundredths of a millimetre, which checks the controllers themselves,
# apart from the friction they do not compensate.
#
#   vfc-hil simulate --config ideal.yaml [--controller two_loop]
#
# Every key is documented in vfc_hil/defaults.yaml; keys left out take those defaults.
arm:
  name: cicese-ideal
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

plant:
  coulomb_friction: false    # the plant is exactly the controller's model
  encoder_counts_per_rev: [1024000, 655360]
  initial_q_deg: [45, 90]
  substeps: 4
  actuation_delay_cycles: 1

limits:
  torque_nm: [150, 15]

run:
  duration_s: 20
  steady_state_from_s: 5      # settled by 3 s; one whole lap (12.7 s) fits before 20 s
  settle_band_m: 0.005

# yaml-language-server: $schema=config.schema.json
# The paper's experiment made robust: for an arm that is not the model
#
# configs/arm.yaml with the two-loop law, controller.friction_compensation: adaptive and the
# gravity correction on (controller.adaptive.two_loop.gravity_gain): the controller is told
# neither the Coulomb levels nor any error of its model; it estimates each joint's Coulomb
# level, the error of the model's gravity parameters th4, th5 and a dry friction level by joint
# position (ripple) on line (estimates.csv). The integrators hold what a limit cut
# (controller.anti_windup) and the velocity comes from an observer (controller.velocity).
# The recommended option: 0.04 mm nominal, 0.55 mm and 2.65 mm at the robustness suite's two
# cases with Stribeck friction, under 0.25 mm in the others (vfc-hil sweep --suite robustness
# --config arm-robust); over the box of plants (vfc-hil sweep --suite robustness-box --config
# arm-robust --duration 45 --set run.steady_state_from_s=15) median 1.37 mm, where joints stick
# and slip up to 97 mm, and the four plants whose joint 2 its torque limit cannot break away
# stop (docs/results.md, The box of plants; arm-robust-2khz.yaml holds stick-slip better).
#
#   vfc-hil simulate --config arm-robust.yaml
#   vfc-hil run --config arm-robust.yaml --lockstep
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
  kind: two_loop             # the two-loop law: the inverse-dynamics one rings with 2 periods
                             # of actuation delay once it adapts (docs/model.md)
  friction_compensation: adaptive
  anti_windup: true          # what a limit cut is not integrated or adapted to: without, the
                             # stiff inner loop wound up on 42 of the box's 97 plants and stopped
                             # (docs/model.md, Integrators that know the limits)
  velocity:
    estimator: observer      # the velocity from an observer driven by the commanded acceleration:
    bandwidth_rad_s: [250, 250]  # with the anti-windup, every plant of the box the arm can move
                             # completes (docs/model.md, Integrators that know the limits); a
                             # coarser encoder gets less by noise_rad_s (docs/model.md, The velocity)
  inverse_dynamics:
    kp: [2000, 2000]
    kv: [20, 20]
  two_loop:
    kp: [550, 550]           # a stiffer inner loop than the defaults' (kp 250, kv 30): it holds
    kv: [100, 100]           # the Stribeck level at the reversals, and the update's integral
    k: [25, 25]              # weight may grow (measured over the suite and 40 s, docs/model.md)
  adaptive:
    velocity_scale_rad_s: [0.003, 0.003]  # arm-adaptive's: with the Euler velocity joint 1's
                             # had to be 0.008 (0.003 made the smooth sign a relay with the model
                             # error); with the observer 0.003 holds, 0.04 mm nominal (0.10)
    max_nm: [30, 8]            # twice arm-adaptive's: the level may be twice the identified one
    initial_nm: [0, 0]
    gravity_max_fraction: 0.5
    gravity_band_m: 0.001
    inverse_dynamics:
      gain: [6000, 15]
      integral_weight: 15
      gravity_gain: [0, 0]
    two_loop:
      gain: [100, 0.5]       # faster than arm-adaptive's [40, 0.2]: the Coulomb level is
                             # nearer its value at the first reversal (measured, docs/model.md)
      integral_weight: 30    # c in y = e_v + c z, below min eig kv
      gravity_gain: [60, 5]  # Gamma_g for dth4, dth5
      position_gain: [1000, 5]  # Gamma_p: dry friction levels by joint position (ripple)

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

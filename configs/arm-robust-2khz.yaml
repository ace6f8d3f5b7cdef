# yaml-language-server: $schema=config.schema.json
# arm-robust.yaml at 2 kHz with a stiffer velocity loop: for an arm whose friction sticks and slips
#
# Where a joint's friction falls with speed (Stribeck friction) its slope is a negative damping
# that only a velocity loop with a gain above it holds, and a sampled loop's gain stays below its
# rate: at 400 Hz no gain holds the box of plants' strongest Stribeck friction, and the joints
# stick and slip (docs/model.md, The box of plants: what stands in the way). At 2 kHz the inner
# loop takes kv 400 (arm-robust's 100) and the velocity observer 1000 rad/s (250). What a period
# of 0.5 ms needs, as configs/arm-2khz.yaml says: the feedback deadline 0.4 ms, the SYNC send
# tolerance 0.2 ms, the embedded arm one RK4 step a period. The drives apply a torque at the next
# cycle and limits.torque_step_nm bounds a cycle's step, so the actuation delay is a fifth of
# 400 Hz's in time and the torque may change five times as fast: those, with the stiffer loop,
# are what the faster loop buys. In real time 2 kHz takes a computer that keeps it (on this
# project's 2-core test machine, 0.5 to 4 % of the cycles missed). Over the box of plants (vfc-hil sweep --suite robustness-box --config
# arm-robust-2khz --duration 45 --set run.steady_state_from_s=15): 0.02 mm nominal, median
# 0.39 mm (arm-robust's 1.37), the worst completed 2.76 mm (97), and the four plants whose joint
# 2 its torque limit cannot break away stop; the robustness suite's worst 0.58 mm (combined)
# (docs/results.md).
#
#   vfc-hil simulate --config arm-robust-2khz.yaml
#   vfc-hil run --config arm-robust-2khz.yaml --lockstep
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
                             # stiff inner loop of arm-robust wound up on 42 of the box's 97
                             # plants and stopped
                             # (docs/model.md, Integrators that know the limits)
  velocity:
    estimator: observer      # the velocity from an observer driven by the commanded acceleration:
    bandwidth_rad_s: [1000, 1000]  # omega_o T 0.5; a coarser encoder gets less by noise_rad_s
                             # (docs/model.md, The velocity)
    noise_rad_s: 0.005       # half the default: the stiffer loop passes the counts' noise on
                             # (16,000 counts a revolution: 1.12 mm with 0.01, 0.37 with this)
  inverse_dynamics:
    kp: [2000, 2000]
    kv: [20, 20]
  two_loop:
    kp: [550, 550]           # kv 400 against arm-robust's 100: a gain the negative damping of
    kv: [400, 400]           # Stribeck friction needs (250 left more at most of the box's
    k: [25, 25]              # hardest plants, 600 a larger worst; docs/model.md)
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
  period_s: 0.0005
  clock: realtime
  feedback_timeout_s: 0.0004
  sync_send_tolerance_s: 0.0002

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
  substeps: 1
  actuation_delay_cycles: 1

limits:
  torque_nm: [150, 15]
  # The paper's circle keeps the tip in x1 0.12..0.64 m, x2 0.00..0.52 m: a box 0.1 m around it.
  workspace_m: [[0.0, 0.75], [-0.1, 0.65]]

run:
  duration_s: 20
  steady_state_from_s: 5      # settled by 3 s; one whole lap (12.7 s) fits before 20 s
  settle_band_m: 0.005

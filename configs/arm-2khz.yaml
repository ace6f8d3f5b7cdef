# yaml-language-server: $schema=config.schema.json
# The paper's experiment at 2 kHz: arm.yaml with a period of 0.5 ms
#
# configs/arm.yaml (Moreno & Kelly 2002, section 3: the CICESE arm, the circle of radius 0.2 m
# at 0.1 m/s, CiA 402 drives simulated on an in-process CAN bus) with the loop at 2 kHz, five
# times the paper's rate. What a period of 0.5 ms needs, each checked by the configuration:
#
# - the feedback deadline inside the period (loop.feedback_timeout_s 0.4 ms);
# - a SYNC whose send took longer than loop.sync_send_tolerance_s gives no sample, and that
#   must be at most the feedback deadline: 0.2 ms (the embedded arm answers inside that
#   send, in about 80 us at the median here);
# - the embedded arm's plant one RK4 step a period (plant.substeps 1: 0.5 ms, finer than
#   arm.yaml's four of 0.625 ms), so that its answer fits in that tolerance.
#
# Two drives on 1 Mbit/s classic CAN are at the bus's limit here (a SYNC, two TPDOs and two
# RPDOs are about 450 bit times, 0.45 ms): on a real bus, 2 kHz takes CAN FD or fewer frames.
#
#   vfc-hil run --config arm-2khz.yaml [--controller two_loop]
#   python tools/bench_loop.py --config configs/arm-2khz.yaml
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

# yaml-language-server: $schema=config.schema.json
# arm.yaml over SocketCAN (vcan0), the simulated arm in its own process (firmware-sim)
#
# Moreno & Kelly 2002, section 3, on the CICESE direct-drive arm: trace a circle of radius
# 0.2 m about (0.318, 0.318) m at 0.1 m/s, starting at x(0) = (0.636, 0). The simulated plant
# has Coulomb friction; the controller compensates viscous friction only, as on the real arm,
# which leaves a steady-state contouring error of about 4 mm.
#
# The same as arm.yaml over SocketCAN (vcan0), with the simulated arm in its own process, as the
# real drives would be:
#
#   firmware-sim --config arm-socketcan.yaml &
#   vfc-hil run --config arm-socketcan.yaml [--lockstep]
#
# (firmware-sim takes --lockstep too: both sides must agree on the clock.) Where the kernel has
# no CAN, the source tree's tools/uml-vcan -- COMMAND runs both inside user-mode Linux with
# vcan0 up.
#
# The simulated drives play what a bench has: third-party CiA 402 drives with their vendor's
# power-on PDO mapping (TPDO1 statusword only, event-driven; TPDO2 statusword and position;
# RPDO1 controlword only; statusword bit 14 the vendor's) and no SYNC-counter echo. Start-up
# maps the PDOs cia402.pdo names and proves them before any enable; the feedback check is the
# one any drive passes (docs/bench.md).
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
  period_s: 0.0025
  clock: realtime

bus:
  interface: socketcan
  channel: vcan0

drives:
  node_ids: [1, 2]

cia402:
  rated_torque_nm: [50, 5]
  feedback: window           # any CiA 402 drive; time-stamp where it maps 0x1013
  pdo:
    rpdo: [[0x6040, 0x6071]]
    tpdo: [[0x6041, 0x6064, 0x6077]]

simulator:
  embedded: false            # the simulated arm is its own process: firmware-sim --config FILE
  cia402_drive:
    mapping: third-party     # the vendor's power-on PDOs, which start-up replaces
    sync_echo: false         # no counter in any statusword bit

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

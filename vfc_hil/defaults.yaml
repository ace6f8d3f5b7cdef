# Every key a configuration may hold, with its default: the paper's experiment (Moreno & Kelly
# 2002) on the CICESE arm. A user's file is laid over this one; unknown keys are errors.
arm:
  name: null                 # label of this arm in summaries and telemetry keys (default: the preset)
  preset: cicese             # cicese | pelican | null (then give every parameter below)
  # Any preset parameter may be overridden, each a pair [joint1, joint2] in SI units:
  # link_length_m, com_m, mass_kg, inertia_kgm2, viscous_friction_nms, coulomb_friction_nm;
  # and gravity_mps2 (a number).

field:
  kind: circle
  center_m: [0.318, 0.318]
  radius_m: 0.2
  speed_mps: 0.1             # V0: |v(x)| everywhere
  blend_width_m: 0.02        # delta: normal convergence rate is speed / blend_width
  direction: ccw             # ccw | cw

controller:
  kind: inverse_dynamics     # inverse_dynamics | two_loop
  friction_compensation: viscous   # viscous | none (Coulomb friction is never compensated)
  # Gains: a pair [a, b] means diag(a, b); a 2x2 list [[a, b], [b, d]] is a full symmetric
  # matrix. Every gain matrix must be positive definite.
  inverse_dynamics:
    kp: [2000, 2000]         # 1/s^2 on the task-space integral xi
    kv: [20, 20]             # 1/s on the field error v(x) - xd
  two_loop:
    kp: [250, 250]           # 1/s^2 on the joint velocity error integral z
    kv: [30, 30]             # 1/s on the joint velocity error
    k: [25, 25]              # 1/s on the task-space integral xi

loop:
  period_s: 0.0025           # T: 400 Hz, the paper's sampling rate
  clock: realtime            # realtime: SYNC every period on the wall clock; lockstep: as fast
                             # as the arm answers, the simulated arm advancing exactly T a SYNC
  feedback_timeout_s: 0.002  # realtime: both TPDOs must arrive this long after SYNC
  lockstep_timeout_s: 1.0    # lockstep: the same bound, generous (a stalled process, not a late frame)
  max_missed_cycles: 4       # consecutive cycles without every TPDO in time that are tolerated
                             # (counted; the drives hold their last torque); one more stops the run
  spin_s: 0.0003             # sleep until this long before each deadline, then spin on the clock
  realtime_priority: 0       # SCHED_FIFO priority 1..99 for the loop; 0 leaves the scheduler alone
  cpu_affinity: []           # CPUs to pin the service to, e.g. [1]; [] leaves it free
  gc: freeze                 # default | freeze (collect and freeze the heap before the loop, and
                             # hold off full collections while it runs) | disable
  status_interval_s: 0.25    # refresh of the live status line on a terminal

bus:                         # handed to python-can's can.Bus(**bus) as it is: any interface works
  interface: virtual         # e.g. socketcan with channel can0 and bitrate 1000000 on the bench
  channel: vfc-hil

drives:                      # two CiA 402 servo drives in cyclic synchronous torque mode
  node_ids: [1, 2]           # joint 1, joint 2
  rated_torque_nm: [50, 5]   # 0x6076: torques travel in per mille of it (0.05 and 0.005 N m steps)
  heartbeat_period_ms: 100   # 0x1017 written into each drive
  heartbeat_timeout_ms: 300  # the service stops when a drive's heartbeat is silent this long
  boot_timeout_s: 5          # wait for each drive's boot-up (or heartbeat) this long
  sdo_timeout_s: 0.5         # one SDO transfer

master:                      # the service as a CANopen node
  node_id: 100               # its heartbeat goes out on 0x700 + node_id
  heartbeat_period_ms: 50
  drive_consumer_timeout_ms: 200   # 0x1016 in each drive: it stops when the service is silent this long
  abort_connection_option: 3       # 0x6007 on heartbeat loss: 1 fault, 2 disable voltage, 3 quick stop
  quick_stop_option: 2             # 0x605A: 2 = stop, then switch on disabled

simulator:
  embedded: true             # run the simulated arm in this process on the same (virtual) bus;
                             # false: real drives, or `firmware-sim --config FILE` in its own process

plant:
  coulomb_friction: true     # the real arm has it; the controller does not compensate it
  encoder_counts_per_rev: [1024000, 655360]
  initial_q_deg: [45, 90]    # q(0): tip at x(0) = (0.636, 0) m on the CICESE arm
  substeps: 4                # RK4 steps per control period
  actuation_delay_cycles: 1  # 1: a torque takes effect at the next sample, as a CiA 402 drive does

limits:
  torque_nm: [150, 15]       # saturation of the commanded torque, per joint

run:
  duration_s: 20
  steady_state_from_s: 10    # start of the window the steady-state figures are taken over
  settle_band_m: 0.005       # settling time: after it |e_C| stays inside this band
  log_chunk_rows: 400        # samples.csv is flushed every this many rows (1 s at 400 Hz)
  out_dir: runs              # run directories are created under it

zenoh:                       # telemetry: vfc/<arm>/telemetry, status, events; cmd/stop (docs/telemetry.md)
  enabled: true
  listen: ["tcp/127.0.0.1:7447"]   # the service listens here; monitor/record/stop connect here
  connect: []                # or connect to a router; loopback endpoints only on this machine
  key_prefix: vfc
  batch_cycles: 40           # samples per telemetry message: 10 messages/s at 400 Hz
  queue_batches: 64          # messages waiting to be sent; beyond, the oldest are dropped (counted)
  status_interval_s: 0.25
  shared_memory: false       # zenoh's shared memory transport (files in /dev/shm)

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

# Every key a configuration may hold, with its default: the paper's experiment (Moreno & Kelly
# 2002) on the CICESE arm. A user's file is laid over this one; unknown keys are errors.
arm:
  name: null                 # label of this arm in summaries and telemetry keys (default: the preset)
  preset: cicese             # cicese | pelican | null (then give every parameter below)
  # Any preset parameter may be overridden, each a pair [joint1, joint2] in SI units:
  # link_length_m, com_m, mass_kg, inertia_kgm2, viscous_friction_nms, coulomb_friction_nm;
  # and gravity_mps2 (a number).

field:
  kind: circle               # circle | ellipse | superellipse | spline (docs/model.md, Contours)
  center_m: [0.318, 0.318]   # circle, ellipse, superellipse
  radius_m: 0.2              # circle
  semi_axes_m: null          # ellipse, superellipse: [a, b], along x1 and x2 before the rotation
  rotation_deg: 0            # ellipse, superellipse: turned counter-clockwise about center_m
  exponent: 4                # superellipse: |x/a|^p + |y/b|^p = 1, p > 2 (larger: squarer corners)
  waypoints_m: null          # spline: [[x1, x2], ...] (at least 4), the closed C2 spline through them
  waypoints_file: null       # spline: or a CSV file of x1, x2 lines, relative to the config file
  speed_mps: 0.1             # V0: |v(x)| everywhere (the most, with max_accel_mps2)
  blend_width_m: 0.02        # delta: normal convergence rate is speed / blend_width
  direction: ccw             # ccw | cw
  max_accel_mps2: null       # null: constant speed; else the speed along the contour slows where
                             # it bends, V = min(speed, sqrt(max_accel / curvature)), and changes
                             # by at most max_accel (tangential), so that corners stay within the
                             # torque limits

controller:
  kind: inverse_dynamics     # inverse_dynamics | two_loop (the paper's) | passive (Li & Horowitz's
                             # passive velocity field control, controller.passive below)
  friction_compensation: viscous   # viscous | none | adaptive | observer. viscous: Fv qd
                             # from the arm's viscous coefficients, Coulomb friction left
                             # unmodelled (the paper's); none: no friction term; adaptive and
                             # observer add to the viscous term an estimate of what is left
                             # (the Coulomb level is never told: docs/model.md)
  anti_windup: false         # true: the law bounds its torque's steps by limits.torque_step_nm
                             # itself, and on a sample where that bound or limits.torque_nm
                             # changed the torque it holds its integrators and the adaptive
                             # estimates (docs/model.md, Integrators that know the limits);
                             # inverse_dynamics and two_loop. false: the paper's law
  velocity:
    estimator: euler         # euler | observer. euler: (q_k - q_(k-1)) / T, the paper's;
                             # observer: an extended state observer per joint, driven by the
                             # acceleration the law commanded and corrected by the counts, which
                             # keeps its noise low with coarse encoders (docs/model.md, The
                             # velocity); inverse_dynamics and two_loop
    bandwidth_rad_s: [250, 250]  # omega_o: the observer's error poles at exp(-omega_o T); lower
                             # passes less of the counts' quantization and follows what the model
                             # does not explain (friction) later; omega_o * loop.period_s < 1
    delay_cycles: 1          # the drives apply a torque this many cycles after it is computed
                             # (CiA 402: at the next SYNC), so the observer's acceleration is the
                             # one commanded this many cycles before
    noise_rad_s: 0.01        # rms velocity noise the counts' rounding may leave: a joint whose
                             # encoder is too coarse for it at bandwidth_rad_s gets the highest
                             # bandwidth that keeps it (16,000 counts a revolution: about
                             # 125 rad/s); drives that report whole counts (CiA 402) only;
                             # 0: bandwidth_rad_s whatever the encoder
  # Gains: a pair [a, b] means diag(a, b); a 2x2 list [[a, b], [b, d]] is a full symmetric
  # matrix. Every gain matrix must be positive definite.
  inverse_dynamics:
    kp: [2000, 2000]         # 1/s^2 on the task-space integral xi
    kv: [20, 20]             # 1/s on the field error v(x) - xd
  two_loop:
    kp: [250, 250]           # 1/s^2 on the joint velocity error integral z
    kv: [30, 30]             # 1/s on the joint velocity error
    k: [25, 25]              # 1/s on the task-space integral xi
  # friction_compensation: adaptive. Each joint's Coulomb level Fc_hat estimated on line and
  # applied as Fc_hat * tanh(qd_des / velocity_scale), qd_des the joint velocity the law asks for
  # (smooth in a signal without the Euler velocity's noise, so that the torque does not chatter).
  adaptive:
    velocity_scale_rad_s: [0.003, 0.003]  # epsilon of the smooth sign: below this |qd_des| the
                             # compensation fades to zero through the reversal (smaller: closer
                             # to sign(qd), with steeper torque steps as qd_des reverses)
    max_nm: [15, 5]          # the projection's bound: Fc_hat stays in [0, max_nm], whatever the
                             # errors do (keep it above the true level, which it must contain)
    initial_nm: [0, 0]       # the estimate at start-up, in [0, max_nm]
    # The gravity correction (with a law's gravity_gain above 0): the model's gravity
    # g(q) = Y_g(q) (th4, th5) is corrected by dth_hat, adapted with the same error y, because
    # a plant heavier or lighter than the model leaves an error of the sign of a position that
    # the Coulomb estimate, of the sign of a velocity, cannot hold (docs/model.md).
    gravity_max_fraction: 0.5  # the projection: |dth_hat_i| <= this times the model's th_i
                             # (|th_i|), so the correction never more than halves or doubles
    gravity_band_m: 0.001    # it adapts only while |e_C| is below this: on the approach to the
                             # contour the regressor hardly changes and the estimate would take
                             # what the Coulomb estimate has not reached yet, then be wrong at
                             # the first reversal (measured: docs/model.md)
    # With a law's position_gain above zero, each joint's dry friction level also varies with
    # its position (seal or gear ripple, a tight spot): position_bins levels a revolution,
    # linearly interpolated, added to Fc_hat and adapted with the same error y (docs/model.md,
    # Friction that varies with position).
    position_bins: 360       # levels a revolution per joint: 1 degree apart
    position_max_nm: [40, 10]  # the projection: each level within +- this [N m]
    position_band_m: 0.001   # they adapt only while |e_C| is below this, as gravity_band_m
    # Fc_hat' = gain * s . M^-1 y, y the law's error (docs/model.md): units differ by law. A
    # larger gain converges sooner (these: within 5 % in 2 to 5 s) and reacts more to the
    # mismatch at each reversal; per joint, because M^-1 is about 25 times larger on joint 2.
    # c > 0 hands the friction from the integral action over to Fc_hat, which removes the error
    # the integrator's wrong sign leaves at each reversal; nearer Kv, sooner.
    inverse_dynamics:
      gain: [6000, 15]       # N^2 s^2, per joint; y = J^T (v - xd + c xi)
      integral_weight: 15    # c [1/s], weight of xi in y; 0 <= c < the smallest eigenvalue of kv
      gravity_gain: [0, 0]   # Gamma_g (as gain) of the gravity correction, above; 0: none
      position_gain: [0, 0]  # Gamma_p (as gain) of the levels by position, above; 0: none
    two_loop:
      gain: [40, 0.2]        # N^2 m^2 s^2, per joint; y = qd_des - qd + c z
      integral_weight: 20    # c [1/s], weight of z in y; 0 <= c < the smallest eigenvalue of kv
      gravity_gain: [0, 0]   # Gamma_g (as gain) of the gravity correction, above; 0: none
      position_gain: [0, 0]  # Gamma_p (as gain) of the levels by position, above; 0: none
  # friction_compensation: observer. A generalized-momentum observer estimates the joint torque
  # the model leaves out (Coulomb friction, a model error) and the controller adds it.
  observer:
    bandwidth_rad_s: [50, 50]  # K_O: the estimate follows with time constant 1/K_O (20 ms);
                             # higher follows friction's reversals sooner but passes more of the
                             # Euler velocity's noise to the torque; K_O * loop.period_s < 1
    delay_cycles: 1          # the drives apply a torque this many cycles after it is computed
                             # (CiA 402: at the next SYNC, as plant.actuation_delay_cycles)
  # kind: passive. The arm with a fictitious flywheel, the augmented field's kinetic energy held
  # at energy_j, a coupling torque that does no work (docs/model.md). Takes friction_compensation
  # viscous, none or observer (adaptive's update needs the paper's laws' error).
  passive:
    gamma: 0.04              # 1/(J s): the velocity error decays at 2 gamma energy_j (160 1/s
                             # here, 0.4 / loop.period_s): higher follows the field more stiffly
                             # against friction with larger torque steps; at 400 1/s the delay
                             # and the Euler velocity make it chatter at the slew bound
    energy_j: 2000           # Ebar [J]: must exceed the arm's own 1/2 V^T M V (0.19 J at most on
                             # the paper's task; a run that reaches it stops); far above, the
                             # flywheel holds nearly all of it, and the energy an uncompensated
                             # friction drains (about 1 W here) slows the arm by little: the speed
                             # falls as sqrt(1 - drained / energy_j)
    flywheel_inertia_kgm2: 1.0  # M_F: scales only the flywheel's speed (sqrt(2 Ebar / M_F))
    speed_scale: 1.0         # beta in (0, 1]: the flywheel starts with beta^2 energy_j, the arm
                             # at rest, and the arm converges to beta times the field (1: the tip
                             # at field.speed_mps)

loop:
  period_s: 0.0025           # T: 400 Hz, the paper's sampling rate
  clock: realtime            # realtime: SYNC every period on the wall clock; lockstep: as fast
                             # as the arm answers, the simulated arm advancing exactly T a SYNC
  feedback_timeout_s: 0.002  # realtime: both TPDOs must arrive this long after SYNC
  lockstep_timeout_s: 1.0    # lockstep: the same bound, generous (a stalled process, not a late frame)
  stop_wait_s: 0.2           # lockstep: the stop waits at most this long for each SYNC's answers
                             # (two processes in user-mode Linux answer in about 1 ms, but stall);
                             # real time: the feedback deadline, and up to this long while other
                             # frames keep coming (answers queued behind a flood)
  max_missed_cycles: 4       # consecutive cycles without a usable sample (a TPDO late, missing
                             # or answering another SYNC; a sample refused as implausible) that
                             # are tolerated (counted; the drives hold their last torque); one
                             # more stops the run. (Whatever this says, a drive that answers
                             # none of 7 SYNCs in a row stops it: a TPDO echoes its SYNC's
                             # counter modulo 8, and its next answers could pass for others')
  max_malformed_cycles: 4    # consecutive cycles with a malformed frame from a drive that are
                             # tolerated (counted and ignored); one more stops the run
  spin_s: 0.0003             # sleep until this long before each deadline, then spin on the clock
                             # (realtime): the spin's upper bound with spin_adaptive, else its length
  spin_adaptive: true        # spin as long as the recent wake-ups need (how late the sleep
                             # returned): a high quantile of them times a margin, within
                             # spin_min_s..spin_s; more wake-ups it did not cover than the
                             # quantile leaves out, or one a period late, widen it at once
  spin_min_s: 0.00002        # the adaptive spin's lower bound
  spin_quantile: 0.99        # of the wake-ups of a window, the one the spin must cover ...
  spin_margin: 1.3           # ... times this (covering more than 99 % keeps the SYNC lateness
                             # p99 that of a spin that covers all)
  spin_window_cycles: 1000   # wake-ups a window: the spin settles on each window's quantile
  spin_narrow_s: 2.0         # a shorter need lowers the spin with this time constant (a longer
                             # one raises it at the window's end)
  sync_send_tolerance_s: 0.0005  # realtime: a SYNC whose send takes longer (the loop was
                             # preempted) has no well-known time: that cycle gives no sample (a
                             # fifth of T: a velocity off by at most 20 % in one sample, and
                             # never the spike of a stall of milliseconds). The embedded arm
                             # answers inside the send (0.1-0.2 ms): a slow answer costs a sample
  min_sync_gap_periods: 0.5  # realtime: after a late SYNC, a deadline nearer it than this many
                             # periods is skipped (no SYNC burst; the Euler interval stays >= T/2)
  send_timeout_s: 0.002      # every CAN send waits at most this long for room on the bus; a send
                             # that cannot go out by then is a fault of the bus
  max_gap_s: 0.03            # longer than this without a used sample stops the run, whatever the
                             # cause (a stalled process, a flooded bus, skipped deadlines)
  stall_timeout_s: 0.25      # a call that blocks this long (a CAN send that never returns) is
                             # interrupted by the watchdog: the run stops on a stall
  max_error_frame_cycles: 4  # consecutive cycles with a CAN error frame that are tolerated
                             # (counted); one more stops the run
  realtime_priority: 50      # realtime clock: SCHED_FIFO priority 1..99 for the loop, as a
                             # deployed real-time loop runs (refused without CAP_SYS_NICE: a
                             # warning, and the run goes on); 0 leaves the scheduler alone
  cpu_affinity: []           # CPUs to pin the service to, e.g. [1]; [] leaves it free
  lock_memory: true          # realtime clock: mlockall the process's memory for the loop, so that
                             # no page fault stalls a cycle (refused under a low RLIMIT_MEMLOCK:
                             # a warning, and the run goes on; docs/realtime.md); false: never asked
  gc: freeze                 # default | freeze (collect and freeze the heap before the loop, and
                             # hold off full collections while it runs) | disable
  status_interval_s: 0.25    # refresh of the live status line on a terminal
  miss_window_s: 0.25        # a loop that keeps missing cycles is a fault, not only one that
  max_miss_fraction: 0.25    # misses a run of them: more than this fraction of the cycles of
                             # any window this long missed (no sample used, RPDOs late, skipped
                             # deadlines) stops the run (a thread that starves the loop)

bus:                         # handed to python-can's can.Bus(**bus) as it is: any interface works
  interface: vfc-inproc      # vfc-hil's in-process bus (the embedded arm answers inside the send);
                             # e.g. socketcan with channel can0 and bitrate 1000000 on the bench
  channel: vfc-hil

drives:                      # the two drives of the joints
  protocol: cia402           # cia402: CiA 402 servo drives in cyclic synchronous torque mode
                             # (the cia402 section); odrive: ODrive axes
                             # over CANSimple, firmware 0.6 (the odrive section; of this one,
                             # node_ids, heartbeat_timeout_ms and boot_timeout_s); mit: MIT
                             # mini-cheetah actuators (the mit section; of this one, node_ids, the
                             # motor ids, and boot_timeout_s). Each protocol's section has
                             # its defaults in its own package: vfc_hil/drives/<protocol>/
                             # defaults.yaml
  node_ids: [1, 2]           # joint 1, joint 2 (ODrive: 0..62, node_id << 5 | cmd_id)
  heartbeat_timeout_ms: 300  # the service stops when a drive's heartbeat is silent this long
                             # (longer than cia402.heartbeat_period_ms or odrive.heartbeat_period_ms)
  boot_timeout_s: 5          # wait for each drive's boot-up (or an ODrive's heartbeat) this long

simulator:
  embedded: true             # run the simulated arm in this process on the same (in-process) bus;
                             # false: real drives, or `firmware-sim --config FILE` in its own process
  brakes: [false, false]     # CiA 402 drives: whether each joint has a holding brake, engaged while
                             # its drive produces no torque; without one (the direct-drive CICESE
                             # arm), a joint is free once its drive let it go, and falls. Before
                             # its drive first produces torque a joint rests on its support
  # Injected faults, to test the service's reactions; `--inject SPEC` of firmware-sim and of
  # `vfc-hil run` (embedded arm) appends to this list. SPEC is FAULT[:NODE]@SECONDS: from SECONDS
  # of the arm's own time on (the sum of its steps since the first SYNC of the cyclic phase:
  # k * loop.period_s at the k-th SYNC in lockstep, k = 0 the first), on drive NODE (left out:
  # every drive). The TPDO answering the SYNC at which a fault begins already shows it. FAULT:
  #   silent-drive    sends nothing more (no TPDO, heartbeat, EMCY, SDO answer), still hears the bus
  #   dropped-tpdo    its TPDOs are not sent; its heartbeats still are
  #   delayed-tpdo    its TPDOs leave tpdo_delay_s after their SYNC
  #   encoder-glitch  its reported position jumps by encoder_glitch_counts, and stays offset
  #   drive-fault     it faults once: EMCY 0x5000 (device hardware), statusword FAULT
  #   lost-sync       it stops hearing SYNC: no TPDO, RPDOs not applied; then its SYNC watchdog
  inject: []                 # e.g. ["drive-fault:2@1.5", "lost-sync@3"]
  tpdo_delay_s: 0.005        # delayed-tpdo: how long after its SYNC a TPDO leaves, s
  encoder_glitch_counts: 100000   # encoder-glitch: the jump of the position, encoder increments
  # Each simulated drive's own protection, with or without injected faults:
  sync_timeout_ms: 100       # SYNC watchdog: no SYNC this long while producing torque (armed by
                             # the first SYNC of a cyclic phase) -> react as on the master's
                             # heartbeat loss (0x6007, master.abort_connection_option), EMCY 0x8240;
                             # with the lockstep clock, loop.lockstep_timeout_s longer (the service
                             # may wait that long for a TPDO before its next SYNC)
  sync_window_periods: 1      # the drives' power-on 0x1007 synchronous window, in periods (0: no
                             # window, as most vendors ship it); the master may write 0x1007 (us).
                             # Real time: a synchronous TPDO that cannot leave within the window
                             # after its SYNC is not sent, rather than arrive after the next SYNC
  fault_torque_permille: [3200, 3200]  # a target torque beyond this, per mille of the rated torque,
                             # faults the drive (EMCY 0x8311); above the service's saturation
                             # (limits.torque_nm over drives.rated_torque_nm: 3000 per mille)
  cia402_drive:              # what kind of CiA 402 drive each simulated one is (its power-on
                             # values come back at NMT reset node or reset communication)
    mapping: ours            # its power-on PDOs, which the master may remap over SDO (CiA 301):
                             #   ours         RPDO1 controlword + target torque, TPDO1 statusword +
                             #                position actual + torque actual, both synchronous
                             #                (transmission type 1); the other PDOs disabled
                             #   third-party  a typical vendor's: RPDO1 controlword only, applied
                             #                at once (type 255); TPDO1 statusword only, sent when
                             #                it changes (type 255, no event timer); TPDO2
                             #                statusword + position actual, every SYNC (type 1);
                             #                TPDO3-4, RPDO2-4 disabled; statusword bit 14 set
                             #   static       ours, but the PDO parameters are read-only: any
                             #                write aborts 0x06010002 (no dynamic mapping)
    sync_echo: true          # bits 8, 14, 15 of a synchronous TPDO's statusword echo the SYNC
                             # counter (ours, manufacturer-specific); false: no counter in any bit
    time_stamp: true         # 0x1013 high-resolution time stamp exists and is mappable: the drive's
                             # sampling time of the SYNC in us (lockstep: the arm's time k T)
    max_mapped_objects: 8    # entries a PDO maps at most (1..8); more abort 0x06040042
  # Each simulated ODrive axis (drives.protocol: odrive):
  odrive_encoder_msg_rate_ms: 10  # its axis0.config.can.encoder_msg_rate_ms at power-on (the
                             # firmware's default, 10): it sends its estimates every this many ms
                             # (lockstep: per this many ms of cycle starts, the arm's clock; real
                             # time: the wall clock) besides its answers to remote frames; 0: none
  odrive_encoder_msg_rate_endpoint: 250  # the endpoint id its firmware gives that property (RxSdo
                             # read and write it; other ids are ignored, no answer): set
                             # odrive.encoder_msg_rate_endpoint to it

plant:                       # the simulated arm: of simulate, and of run's embedded or firmware-sim arm
  coulomb_friction: true     # the real arm has dry friction; the controller does not compensate
                             # it (false: no dry friction at all, whatever `friction` says)
  friction:                  # its shape; the level Fc is the plant's coulomb_friction_nm
    model: coulomb           # coulomb: Fc sign(qd), today's; stribeck: (Fc + (Fs - Fc)
                             # exp(-(qd/vs)^2)) sign(qd), a joint breaking away needs Fs > Fc
    static_nm: [null, null]  # stribeck: Fs per joint [N m], at least Fc; null: static_ratio x Fc
    static_ratio: 1.5        # stribeck: Fs / Fc where static_nm is null (>= 1)
    stribeck_velocity_rad_s: [0.01, 0.01]  # stribeck: vs, the speed over which Fs falls to Fc
    ripple_fraction: 0.0     # the dry friction times (1 + this x sin(n q + phase)), in [0, 1]:
                             # a level that varies with the joint's angle (gears, seals); 0: none
    ripple_cycles_per_rev: [12, 12]  # n per joint: ripple periods per joint revolution
    ripple_phase_deg: [0, 0]   # the ripple's phase per joint
  encoder_counts_per_rev: [1024000, 655360]
  initial_q_deg: [45, 90]    # q(0): tip at x(0) = (0.636, 0) m on the CICESE arm
  substeps: 4                # RK4 steps per control period
  actuation_delay_cycles: 1  # periods before a torque takes effect: 1, as a CiA 402 drive applies
                             # its RPDO at the next SYNC; simulate takes any n >= 0, run only the
                             # drives' own 1
  arm: {}                    # the simulated arm's parameters where they differ from `arm` (which
                             # the controller, the pre-check and the limits are told): the names
                             # of `arm`'s, e.g. {mass_kg: [23.9, 4.66]}, to test the controller
                             # against a model error; {}: the plant is the controller's arm

limits:                      # every sample is checked before its torque leaves; a breach stops the run
  # Before motion, the whole contour (reach, |sin q2|, elbow angle, box) and the start posture
  # (plant.initial_q_deg; in `run` also the drives' reported one) are checked against these.
  torque_nm: [150, 15]       # saturation of the commanded torque, per joint
  saturated_s: 0.5           # a torque held at that saturation this long (consecutive) stops the run
  joint_deg: [[-170, 170], [-170, 170]]   # [min, max] of q1 and q2 (mechanical stops of your arm)
  joint_speed_rad_s: [6.28, 6.28]         # |qd| per joint (Euler estimate): one turn a second
  workspace_m: [[0.0, 0.75], [-0.1, 0.65]] # [min, max] of the tip's x1 and x2: 0.1 m around the
                             # paper's circle (x1 0.12..0.64 m, x2 0.00..0.52 m); set your bench's
  min_abs_sin_q2: 0.1        # near the singularity (det J = l1 l2 sin q2): |q2| under ~5.7 deg stops
  torque_step_nm: [5, 0.5]   # the commanded torque changes by at most this per cycle (after the
                             # first, which holds the arm against gravity at once); the paper's
                             # runs change it by at most 2.35 and 0.175 N m
  joint_accel_rad_s2: [0, 0] # a sample implying a joint acceleration beyond this is not used
                             # (counted like a missing one); 0: derived, twice the most the
                             # torque limits can produce with gravity and friction (CICESE:
                             # about 270 and 1140 rad/s^2; the paper's runs reach 7 and 14)

stop:                        # how a run ends (docs/faults.md). Where the feedback is still
                             # trusted (the end of the run, a signal, a remote stop, a limit
                             # breached by a plausible sample, a timing fault), IEC 60204-1
                             # category 1: the loop goes on cycling, brings the arm to rest
                             # (joint damping plus the model's gravity), lowers it to rest_q_deg
                             # and only then turns the torque off; where it is not (a silent
                             # drive, stale or forged feedback, the bus failing, a stall, a bug),
                             # category 0: torque off at once. A second Ctrl-C, or a controlled
                             # stop past one of its bounds, is category 0 at once
  controlled: true           # false: every stop is category 0 (an arm that cannot fall)
  damping_nms: [50, 3]       # the hold law's joint damping, N m s/rad
  stiffness_nm_rad: [400, 60] # lowering: each joint pulled towards its path, N m/rad
  rest_speed_rad_s: 0.02     # a joint slower than this (by its displacement) is at rest ...
  rest_hold_s: 0.05          # ... when it stays so this long
  rest_within_s: 1.0         # the arm must be at rest this long after the decision
  rest_q_deg: [0, 0]         # the posture the arm is lowered to, where gravity needs little or
                             # no torque: hanging (q1 from the downward vertical), or a support
                             # of your bench; checked before motion (joint limits, torque)
  lower_tip_speed_mps: 0.1   # lowering: the tip's peak speed along the path ...
  lower_joint_speed_rad_s: 0.5 # ... and each joint's
  arrive_tolerance_deg: 3    # at the rest posture within this, per joint (dry friction holds
                             # a joint off its path by up to its Coulomb level / stiffness)
  settle_within_s: 2.0       # ... and at rest there within this after the path ends
  max_s: 40                  # the whole controlled stop's bound; checked before motion against
                             # the stop from every posture of the contour

run:
  duration_s: 20
  steady_state_from_s: 5     # the steady-state figures are taken over as many whole laps of
                             # the contour as the run holds from this time on (the error peaks
                             # once a lap; a part of a lap is not comparable); a run without one
                             # whole lap from then has none: null in summary.json, with the reason
  settle_band_m: 0.005       # settling time: after it |e_C| stays inside this band
  timing_warning_fraction: 0.001  # realtime: a run with more cycles than this fraction of
                             # its cycles missing their deadline or their sample (a torque held
                             # a period longer, a velocity over two periods) is warned about:
                             # its figures are not those of the controller alone
  timing_warning_p99_periods: 0.1  # realtime: so is a run whose p99 SYNC lateness exceeds this
                             # fraction of the period (each late SYNC is a torque late too)
  log_chunk_rows: 400        # samples.csv is flushed every this many rows (1 s at 400 Hz)
  out_dir: runs              # run directories are created under it

zenoh:                       # telemetry: vfc/<arm>/telemetry, status, events; cmd/stop (docs/telemetry.md)
  enabled: true
  mode: peer                 # client: join the Zenoh router at `connect` (ROS 2's rmw_zenohd,
                             # docs/ros2.md), listen nowhere: subscribers connect to the router
  listen: ["tcp/127.0.0.1:7448"]   # the service listens here; monitor/record/stop connect here
                             # (not 7447: a Zenoh router's port, zenohd's and rmw_zenohd's)
  connect: []                # or join a router, e.g. ROS 2's rmw_zenohd: ["tcp/127.0.0.1:7447"]
                             # (docs/telemetry.md); loopback endpoints only on this machine
  key_prefix: vfc
  batch_cycles: 40           # samples per telemetry message: 10 messages/s at 400 Hz
  queue_batches: 64          # messages waiting to be sent, beyond which the oldest are dropped
                             # (counted); kept while nothing subscribes, for the first subscriber
  status_interval_s: 0.25
  shared_memory: false       # zenoh's shared memory transport (files in /dev/shm)
  ros2:                      # live ROS 2 topics on the same session, as rmw_zenoh carries them
                             # (docs/ros2.md): `ros2 topic echo` on an rmw_zenoh machine hears them
    enabled: false
    domain_id: 0             # ROS_DOMAIN_ID of the ROS 2 side
    namespace: /             # the node's namespace; relative topics are under it
    node_name: vfc_hil       # the node `ros2 node list` shows
    joint_states_topic: joint_states   # sensor_msgs/msg/JointState, one per sample
    diagnostics_topic: /diagnostics    # diagnostic_msgs/msg/DiagnosticArray, one per status
    type_hash: true          # the types' RIHS01 hash in the key expressions (ROS 2 Jazzy and
                             # later); false: TypeHashNotSupported, as rmw_zenoh on Humble writes

view:                        # `vfc-hil view`: the live web page of a running arm (docs/view.md)
  host: 127.0.0.1            # loopback only: the page has no login and its button stops the arm
                             # (`vfc-hil view --host` serves another address, on purpose)
  port: 8047                 # 0: any free port (the URL printed says which)
  display_rate_hz: 50        # points a second of run time the page draws: a screen shows no more
                             # than that, and 400 Hz would cost the browser 8x the work
  push_interval_s: 0.1       # the page is sent new points at most this often (10 redraws a second)
  history_s: 30              # the time plots keep this much; a page opened mid-run gets it at once
  replay_max_points: 20000   # a replay sends at most this many points of a run (a 20 s run at
                             # 400 Hz is 8000: all of them); longer runs are decimated
  client_queue: 64           # messages waiting for a slow page; beyond, its oldest points are
                             # dropped (and counted) rather than the server's memory growing

foxglove:                    # `vfc-hil view --foxglove`: the live telemetry to Foxglove or
                             # Lichtblick over the Foxglove WebSocket protocol (docs/foxglove.md)
  port: 8765                 # served on 127.0.0.1 at this port (Foxglove's usual); 0: any free one

# The defaults of the cia402 section of vfc-hil's configuration, laid under a config file's own
# keys as vfc_hil/defaults.yaml's are (docs/configuration.md).

cia402:                      # drives.protocol: cia402. Servo drives in cyclic synchronous torque
                             # mode, started and stopped over SDO and NMT (docs/can.md)
  rated_torque_nm: [50, 5]   # 0x6076: torques travel in per mille of it (0.05 and 0.005 N m steps)
  heartbeat_period_ms: 100   # 0x1017 written into each drive
  sdo_timeout_s: 0.5         # one SDO transfer
  torque_actual_tolerance_permille: 0  # torque actual (0x6077) in a TPDO may differ from the
                             # torque the service commanded for that SYNC by this much; beyond,
                             # someone else commands the drive: a stop. The simulated drives
                             # report exactly what they produce; a real drive's 0x6077 is
                             # measured: set its noise band. Checked only where the PDO
                             # layout maps 0x6077
  # How the service knows that a TPDO answers this cycle's SYNC, and not an earlier one (docs/
  # bench.md says what each catches and what it cannot):
  #   window      any drive (CiA 301 only): one answer per SYNC (a TPDO while an earlier SYNC of
  #               that drive is unanswered is not used), the synchronous window 0x1007 written
  #               so that a drive drops a TPDO it could not send in time, and in real time each
  #               TPDO's reception time stamp placed inside its SYNC's window
  #   time-stamp  as window, and the drive's own sampling time, the high-resolution time stamp
  #               0x1013 mapped into a TPDO, must have advanced by the time between the SYNCs
  #   sync-echo   a drive that echoes the SYNC counter in statusword bits 8, 14, 15 (a
  #               manufacturer-specific feature, as the simulated drive's mapping "ours" has):
  #               each TPDO names its SYNC; start-up refuses a drive whose bits do not follow
  feedback: window
  pdo:                       # the mapping start-up writes into each drive in pre-operational
                             # (CiA 301 dynamic mapping, read back), whatever its vendor's was;
                             # a list of object indices per PDO, PDO 1 first. RPDO: one PDO with
                             # the controlword 0x6040 and the target torque 0x6071. TPDO: the
                             # statusword 0x6041 and the position actual 0x6064, and of torque
                             # actual 0x6077, velocity actual 0x606C, the time stamp 0x1013 what
                             # fits: up to 4 TPDOs of 8 bytes (e.g. [[0x6041, 0x6064], [0x6077,
                             # 0x1013]] for a drive that maps fewer entries). All synchronous
                             # (transmission type 1); the PDOs not listed are disabled
    rpdo: [[0x6040, 0x6071]]
    tpdo: [[0x6041, 0x6064, 0x6077]]
  sync_window_periods: 0.4   # 0x1007 written into each drive, in loop periods: a TPDO not sent
                             # this soon after its SYNC is not sent (CiA 301)
  answer_window_periods: 0.5 # window, real time: the service uses no TPDO received later than
                             # this after its SYNC; longer than sync_window_periods by a frame's
                             # time on the bus at least, at most loop.min_sync_gap_periods (the
                             # window closes before the next SYNC can go out)
  reception_timestamps: true # window, real time: place each TPDO by the time stamp python-can
                             # gives it (SocketCAN: the kernel's); false for an adapter whose
                             # time stamps are not this host's clock (start-up says so)
  time_stamp_tolerance_periods: 0.25  # time-stamp: the drive's sampling time may differ from
                             # the time between the SYNCs by this much, in periods (< 1)
  proof_syncs: 5             # after NMT start and before any enable: SYNCs that every drive must
                             # answer with TPDOs of the mapped lengths, taking a zero-torque RPDO
                             # without an EMCY
  proof_timeout_s: 0.5       # each of them is answered within this
  eds: ""                    # the vendor's EDS of the drives: the objects start-up writes and maps
                             # are checked in it (exist, type, access, mappable) before anything
                             # is written; "" none. Relative to the working directory
  master:                    # the service as a CANopen node
    node_id: 100             # its heartbeat goes out on 0x700 + node_id
    heartbeat_period_ms: 50
    drive_consumer_timeout_ms: 200  # 0x1016 in each drive: it stops when the service is silent
                             # this long
    abort_connection_option: 3  # 0x6007 on heartbeat loss: 1 fault, 2 disable voltage, 3 quick stop
    quick_stop_option: 2     # 0x605A: 2 = stop, then switch on disabled

# The defaults of the odrive section of vfc-hil's configuration, laid under a config file's own
# keys as vfc_hil/defaults.yaml's are (docs/configuration.md).

odrive:                      # drives.protocol: odrive. An axis in torque control, input mode
                             # passthrough, is sent its motor torque in N m (Set_Input_Torque,
                             # float32) and asked for its estimates by a remote frame at each
                             # cycle start (Get_Encoder_Estimates: motor turns, float32). Its
                             # cyclic estimates must be off (encoder_msg_rate_ms 0): they could
                             # not be told from the answers. Start-up turns them off itself
                             # given encoder_msg_rate_endpoint, else refuses an axis sending them
  gear_ratio: [1, 1]         # motor turns per joint turn, per joint (the paper's arm is direct
                             # drive: 1). Motor torque = direction * joint torque / gear_ratio
                             # (an ideal gearbox); the joint position is direction * motor turns /
                             # gear_ratio, so the controller counts motor turns (no rounding but
                             # the float32 of the wire)
  direction: [1, 1]          # +1 or -1 per joint: the sign of the motor's positive turn at the joint
  watchdog_timeout_s: 0.1    # axis.config.watchdog_timeout configured in each axis (with
                             # enable_watchdog): fed by every Set_Input_Torque; an axis without one
                             # this long disarms (IDLE, WATCHDOG_TIMER_EXPIRED). The simulated axes
                             # use it (in lockstep longer by loop.max_missed_cycles + 1 times
                             # loop.lockstep_timeout_s, the waits the service may make without a
                             # torque); it must exceed loop.max_gap_s
  heartbeat_period_ms: 100   # heartbeat_msg_rate_ms configured in each axis (the simulated ones
                             # send at it); drives.heartbeat_timeout_ms must be longer
  state_timeout_s: 1.0       # start-up: an axis's heartbeat must show the state it was asked for
                             # (closed loop control), and its answer to the posture check's
                             # request arrive, within this long
  encoder_msg_rate_endpoint: 0  # the endpoint id of axis0.config.can.encoder_msg_rate_ms in the
                             # axes' firmware: the "id" of that path in the flat_endpoints.json
                             # published with that exact firmware version (ODrive's docs, "CAN
                             # Protocol", endpoint access; ids change between versions, and a
                             # wrong one writes 0 to another setting). Given, start-up writes 0 to
                             # it over RxSdo on each axis and reads it back (TxSdo) before closed
                             # loop, refusing an axis where it does not read 0 within
                             # state_timeout_s: the firmware's default cyclic estimates (every
                             # 10 ms) stop, for this power cycle. 0: not given (each axis must
                             # have encoder_msg_rate_ms = 0 saved, set with odrivetool)
  sdo_write_settle_s: 0.1    # after the writes, the bus is read this long before the read-back
                             # is sent: firmware 0.6.11 and later confirm a write with a TxSdo,
                             # which must not be taken for the read's answer (ODrive's example
                             # can_param_access.py waits 0.1 s)

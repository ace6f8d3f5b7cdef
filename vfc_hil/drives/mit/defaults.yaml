# The defaults of the mit section of vfc-hil's configuration, laid under a config file's own
# keys as vfc_hil/defaults.yaml's are (docs/configuration.md).

mit:                         # drives.protocol: mit. MIT mini-cheetah actuators (Ben Katz's
                             # motorcontrol firmware, CubeMars AK in MIT mode) in pure torque
                             # control: each cycle starts with a command to each actuator (kp =
                             # kd = 0, the torque as feed-forward), answered by its reply on the
                             # master's id 0 (position, velocity, torque), docs/mit.md "MIT
                             # mini-cheetah protocol"
  preset: [ak80_9, ak80_9]   # each joint's actuator model, for its ranges: mini_cheetah | ak80_9 |
                             # ak10_9 | ak70_10 (vfc_hil/drives/mit/codec.py PRESETS, with sources)
  ranges:                    # the ranges the actuator's firmware packs its fields over, at its
                             # output; each null (the preset's) or a pair [joint1, joint2] (null
                             # in it: that joint's preset's). They must be the actuator's own
    p_min: null              # rad: the position range, 16 bits (+-12.5 in every preset: 0.38 mrad
    p_max: null              # a count); must hold the joints' limits.joint_deg at the actuator
    v_min: null              # rad/s, 12 bits (the service differences positions instead)
    v_max: null
    kp_max: null             # N m/rad and N m s/rad, 12 bits: sent as 0 (pure torque control)
    kd_max: null
    t_min: null              # N m at the actuator, 12 bits, truncated: 0 N m goes out as half a
    t_max: null              # step below zero; must hold limits.torque_nm at the joint
  gear_ratio: [1, 1]         # actuator output turns per joint turn (a reducer after the actuator;
                             # 1: direct drive). Joint torque = direction * gear_ratio * actuator
                             # torque; the controller counts the actuator's rad
  direction: [1, 1]          # +1 or -1 per joint: the sign of the actuator's positive turn at the joint
  torque_tolerance_nm: [0, 0]  # the torque a reply reports may differ from the torque commanded
                             # for the period it reports by this much, actuator N m; beyond, the
                             # actuator left motor mode (a fault), its CAN timeout zeroed its
                             # commands, or another node commands it: a stop. The simulated ones
                             # report what they produce; a real actuator's is measured: set its
                             # noise band
  can_timeout_s: 0.1         # the actuators' CAN timeout (Katz's CAN_TIMEOUT, in 25 us cycles:
                             # 4000): no command this long in motor mode and it zeroes its
                             # commands. The simulated ones use it (in lockstep longer by
                             # loop.max_missed_cycles + 1 times loop.lockstep_timeout_s); it must
                             # exceed loop.max_gap_s
  state_timeout_s: 0.5       # start-up: each actuator's reply to a frame (the posture poll, the
                             # enter motor mode) must arrive within this long

# One CAN frame of the run's log (`vfc-hil run --can-log`), and what it means in the run's drive
# protocol. /can/frames of `vfc-hil export`.

float64 t              # [s] its time on the run's clock, negative before the first cycle
float64 timestamp      # [s] the log's own timestamp
uint32 arbitration_id  # the CAN identifier
bool is_extended_id    # a 29-bit identifier
uint8 dlc              # the data length code
uint8[] data           # the data bytes
bool is_error_frame    # an error frame
bool is_remote_frame   # a remote frame (RTR)
string kind            # SYNC, RPDO1, TPDO1, Set_Input_Torque, reply, ..., unknown, malformed
int32 node             # the drive it is from or for; -1: none (the bus's, or not known)
string meaning         # one line for a person
# The decoded fields by name (with their unit): a text as it is, any other value as JSON
# (NaN: a value the drive sent as not known).
diagnostic_msgs/KeyValue[] values

# What the service said (vfc-hil/event/1, docs/telemetry.md): a change of state, a fault, or a
# stop requested or happened. /vfc/events of `vfc-hil export` and of `vfc-hil view --foxglove`.

string kind     # state, fault or stop
float64 t       # [s] its time in the run; NaN: it has none of its own
int64 cycle     # the cycle it concerns; -1: none
string message  # one line for a person
int64 seq       # its number in the run, from 0, in the order said; -1: not numbered

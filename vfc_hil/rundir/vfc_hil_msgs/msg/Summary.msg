# How the run ended, once, at its end. /vfc/summary of `vfc-hil export`.

string outcome      # completed, stopped, interrupted, ...
string stop_reason  # why it stopped; empty: no reason
string source       # the file the summary is: summary.json, or a recording's recording.json
string summary      # that file's content, JSON

"""Telemetry over Zenoh: the sample encoding, the session, the publisher and its subscribers.

`schema` and `endpoints` are pure; `session`, `publisher` and `commands` import zenoh. The wire
format is documented in docs/telemetry.md.
"""

# A user's own system with an input (examples/forced_pendulum.py)
_target_: forced_pendulum.ForcedPendulum

# A user's own system (examples/pendulum.py): python -m bench.run hydra.searchpath=[file://PATH/examples/conf] system=pendulum
_target_: pendulum.Pendulum

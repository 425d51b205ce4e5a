# The experimental double pendulum (systems/double_pendulum.py): one free-swing recording at
# 1 kHz in 26 consecutive pieces, x = (phi1, phi2, dphi1, dphi2), 0 upright;
# system.output=phi1|phi2|both; data.train_on=model trains on the identified model.
_target_: systems.double_pendulum.DoublePendulum

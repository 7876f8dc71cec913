"""The controller–plant boundary: the ExoDevice protocol and the simulated device (MuJoCo, the user,
the compiled plant) behind it.
"""

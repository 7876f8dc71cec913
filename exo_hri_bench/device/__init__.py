"""The controller–device boundary a hardware author implements and drives: the ExoDevice protocol,
the wire format, the safety supervisor, the network host and server, link faults, recording. No
simulator: that is :mod:`exo_hri_bench.simulator`.
"""

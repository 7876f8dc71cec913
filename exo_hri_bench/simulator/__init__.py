"""The simulated Indego and its wearer behind the device boundary: the device over MuJoCo, its compiled
plant and scoring, the emulated device side of the wire, and the in-process link to it."""

"""The iCPG method as equations: eq. (2) dynamics and eq. (4) joint references, the exo's targets, HRI
energy and the step detector, the reward (11)–(13), the benchmark's metrics. No simulator: numpy
(and the optional compiled rollout).
"""

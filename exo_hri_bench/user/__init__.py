"""The simulated user: profile (body, intent, band, pulses), the interacting user who acts through
their muscles (the pulse rule), the muscle-redundancy solve, 3CC-r fatigue.
"""

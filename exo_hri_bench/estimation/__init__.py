"""What a real exo can know: sensors, filters, the exo's own dynamics (Pinocchio) and the interaction-
torque estimators (inverse dynamics; learned NARX).
"""

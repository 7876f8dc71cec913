"""The device's controller and its loop: iCPG + estimator + E_eff from the agent, run for one agent
period on a device.
"""

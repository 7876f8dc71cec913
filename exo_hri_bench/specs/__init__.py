"""Task definitions: the physics tasks' specs (tasks/indego/*.json) and the reduced env's scenarios
(tasks/paper/*.json), parsed and validated.
"""

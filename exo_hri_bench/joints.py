"""The four actuated joints of the Indego, in the order every layer uses for its joint arrays (the
controller's references, the model's actuators, the sensors, the estimators, the device's commands).
A constant of the device, so it sits below the layers that share it."""

from __future__ import annotations

#: Left hip, right hip, left knee, right knee.
JOINTS: tuple[str, ...] = ("left_hip", "right_hip", "left_knee", "right_knee")

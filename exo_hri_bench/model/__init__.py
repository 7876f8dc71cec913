"""The physics model: an Indego exoskeleton strapped by compliant cuffs to a muscle-driven human.

dm_control picks an OpenGL backend when first imported. Headless machines need EGL, so EGL is the
default here when its library is installed and the user chose no other (``MUJOCO_GL``). Where it is
missing the choice is left to dm_control: forcing ``egl`` there would make importing dm_control
fail, and with it the physics, although only rendering needs OpenGL.
"""

import ctypes.util
import os

if "MUJOCO_GL" not in os.environ and ctypes.util.find_library("EGL"):
    os.environ["MUJOCO_GL"] = "egl"

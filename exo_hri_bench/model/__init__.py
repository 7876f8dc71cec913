"""The physics model: an Indego exoskeleton strapped by compliant cuffs to a muscle-driven human.

dm_control picks an OpenGL backend when first imported; headless machines need EGL, so it is the
default here unless the user chose another (``MUJOCO_GL``).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

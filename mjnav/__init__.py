"""mjnav: a MuJoCo simulator for embodied indoor navigation (see README.md)."""

import os as _os

# MuJoCo picks its OpenGL platform when it is first imported: headless EGL unless the user chose
# (MUJOCO_GL=osmesa or glfw). Set here, before any ``import mujoco`` of the package's modules.
_os.environ.setdefault("MUJOCO_GL", "egl")

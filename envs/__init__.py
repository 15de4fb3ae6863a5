"""Simulated scenes shared by the sim dataset, the Masquerade renderer and the Gymnasium environment.

Modules, in data-flow order:

* ``catalog``  texture sets, layouts, lighting, kitchens (ids and seen/unseen pools)
* ``scene``    the one MuJoCo world (counter, objects, Panda, hand) and how a clip dresses it
* ``hand``     the MJCF human forearm + hand, its pose parameters and its 21 MediaPipe keypoints
* ``robot``    the Panda's scripted controller (IK + computed torque)
* ``tasks``    the four tasks: placement, robot plan, hand grasp, success test
* ``human``    the hand's trajectory along the simulated object path
* ``camera``   fixed and egocentric camera rigs, projection
* ``render``   human / robot views of one state with their masks
* ``paired``   one paired clip (simulate, render, pack a ``PairedClip``)
* ``splits``   ``SIM_SPLITS`` and ``generate_clips`` (behind ``h2r-bench data build-sim``)

Importing this package is cheap: MuJoCo and robosuite load when a world is first built
(``MUJOCO_GL`` defaults to ``egl``; import this package before ``mujoco``).
"""

import os

# Headless rendering: must be set before the first `import mujoco` anywhere in the process.
os.environ.setdefault("MUJOCO_GL", "egl")

from h2r_bench.envs.splits import SIM_SPLITS, GenerationStats, SimSplit, clip_recipe, generate_clips, get_split, task_texts
from h2r_bench.envs.tasks import TASK_NAMES, TASKS

__all__ = [
    "SIM_SPLITS",
    "TASKS",
    "TASK_NAMES",
    "GenerationStats",
    "SimSplit",
    "clip_recipe",
    "generate_clips",
    "get_split",
    "task_texts",
]

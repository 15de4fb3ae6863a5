"""Gymnasium registration of h2r-bench's environments, without importing Gymnasium at ``import h2r_bench``.

Gymnasium 1.x has no plugin entry points, so a package registers its ids when it is imported. To keep
``import h2r_bench`` cheap, the ids are registered right away only when Gymnasium is already loaded;
otherwise a one-shot import hook registers them the moment ``gymnasium`` itself is imported. Both
``import h2r_bench; gymnasium.make("H2R-Kitchen-v0")`` and
``gymnasium.make("h2r_bench.envs:H2R-Kitchen-v0")`` work either way. Entry points are strings, so the
environment's module (and MuJoCo) load only at ``make``.
"""

from __future__ import annotations

import importlib.util
import sys

# id -> (entry point, max_episode_steps)
ENVS = {"H2R-Kitchen-v0": ("h2r_bench.envs.kitchen_env:H2RKitchenEnv", 40)}


def register_envs() -> None:
    """Register every id in ``ENVS`` with Gymnasium (idempotent)."""
    from gymnasium.envs.registration import register, registry

    for env_id, (entry_point, steps) in ENVS.items():
        if env_id not in registry:
            # Gymnasium's PassiveEnvChecker wrapper breaks after a reset that raised (a clip id typo): its first
            # step unpacks the reset result it never got (TypeError) instead of the env's own EnvOptionError.
            # The full check_env runs over every id in the tests instead (tests/envs).
            register(id=env_id, entry_point=entry_point, max_episode_steps=steps, disable_env_checker=True)


class _AfterGymnasiumImport:
    """Meta-path finder: finds ``gymnasium`` with the normal finders, registers ``ENVS`` once it has run.

    (No ``importlib.abc.MetaPathFinder`` base: importing ``importlib.abc`` alone costs about 30 ms.)
    """

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one-shot: the real finders do the work from here
        spec = importlib.util.find_spec(name)  # the normal finders (this one is gone)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        exec_module = loader.exec_module

        def exec_then_register(module):
            exec_module(module)
            register_envs()

        loader.exec_module = exec_then_register  # this spec's own loader instance
        return spec


def register_on_import() -> None:
    """Register now if Gymnasium is loaded, else when it is first imported."""
    if "gymnasium" in sys.modules:
        register_envs()
    elif not any(isinstance(f, _AfterGymnasiumImport) for f in sys.meta_path):
        sys.meta_path.insert(0, _AfterGymnasiumImport())

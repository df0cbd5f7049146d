"""Register ``walker/Euplotes-v0`` with Gymnasium without importing Gymnasium at ``import walker``.

Importing gymnasium costs ~0.3 s, which ``walker --help`` cannot afford. If gymnasium is already
imported, the environment is registered at once; otherwise a one-shot import hook registers it
the moment gymnasium finishes importing. Either way ``gymnasium.make("walker/Euplotes-v0")`` works
after ``import walker``.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

ENV_ID = "walker/Euplotes-v0"


def register() -> None:
    from gymnasium.envs.registration import register as gym_register, registry
    if ENV_ID not in registry:
        gym_register(id=ENV_ID, entry_point="walker.env:EuplotesEnv",
                     vector_entry_point="walker.env:EuplotesVectorEnv", max_episode_steps=None)


class _Loader(importlib.abc.Loader):
    def __init__(self, inner):
        self.inner = inner

    def create_module(self, spec):
        return self.inner.create_module(spec)

    def exec_module(self, module):
        self.inner.exec_module(module)
        register()


class _Finder(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path, target=None):
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)  # one shot; also keeps find_spec below from recursing
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            spec.loader = _Loader(spec.loader)
        return spec


def install() -> None:
    if "gymnasium" in sys.modules:
        register()
    elif not any(isinstance(f, _Finder) for f in sys.meta_path):
        sys.meta_path.insert(0, _Finder())

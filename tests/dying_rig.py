"""A rig whose render workers die while decoding (for the dead-worker test; spawned workers
import this module by name)."""

from __future__ import annotations

import multiprocessing
import os


class DyingRig:
    """Wraps a rig; ``load_sources`` ends the process when called in a worker process."""

    def __init__(self, rig):
        self.rig = rig

    def __getattr__(self, key):
        if key == "rig":
            raise AttributeError(key)
        return getattr(self.rig, key)

    def load_sources(self, proxy_scale: float = 1.0):
        if multiprocessing.parent_process() is not None:
            os._exit(3)
        return self.rig.load_sources(proxy_scale)

"""A rig whose render workers die while drawing (for the dead-worker test; spawned workers
import this module by name, forked ones inherit the part images the parent decoded)."""

from __future__ import annotations

import multiprocessing
import os


class DyingSources(dict):
    """Part images whose use ends the process when it is a worker process."""

    def __getitem__(self, key):
        if multiprocessing.parent_process() is not None:
            os._exit(3)
        return super().__getitem__(key)


class DyingRig:
    """Wraps a rig; its part images end the process when a worker process draws with them."""

    def __init__(self, rig):
        self.rig = rig

    def __getattr__(self, key):
        if key == "rig":
            raise AttributeError(key)
        return getattr(self.rig, key)

    def load_sources(self, proxy_scale: float = 1.0):
        return DyingSources(self.rig.load_sources(proxy_scale))

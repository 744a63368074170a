"""The brows: the brow poses (height, angle, form) of a face.

The brows' part of `sakuga_render.plan.build_plan` is :func:`plan_brows`; a
shot whose rig has no brow parameter plans no brow channel (its brow
curves, if any, are timed with the body).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..channels import ChannelPlan
from ..interfaces import MotionSource
from ..rig import Parameter
from ..shot import SakugaSettings
from ..timing import TimeMap

__all__ = ["BrowPlan", "plan_brows"]


@dataclass(frozen=True)
class BrowPlan:
    """The brow of a planned shot, beside its channels (role ``brow``)."""

    channels: tuple[str, ...] = ()  # the brow parameters


def plan_brows(parameters: Sequence[Parameter], motion: MotionSource, settings: SakugaSettings,
              tm: TimeMap) -> tuple[list[ChannelPlan], BrowPlan]:
    """The brow channels of a shot (none before the rig names a brow parameter)."""
    return [], BrowPlan()

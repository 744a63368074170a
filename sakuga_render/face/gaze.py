"""The gaze: where the eyes look (pupils and irises that move inside the eyes).

The gaze's part of `sakuga_render.plan.build_plan` is :func:`plan_gaze`; a
shot whose rig has no gaze parameter plans no gaze channel (its eye-ball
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

__all__ = ["GazePlan", "plan_gaze"]


@dataclass(frozen=True)
class GazePlan:
    """The gaze of a planned shot, beside its channels (role ``gaze``)."""

    channels: tuple[str, ...] = ()  # the gaze parameters


def plan_gaze(parameters: Sequence[Parameter], motion: MotionSource, settings: SakugaSettings,
              tm: TimeMap) -> tuple[list[ChannelPlan], GazePlan]:
    """The gaze channels of a shot (none before the rig names a gaze parameter)."""
    return [], GazePlan()

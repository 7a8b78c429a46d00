"""Design analysis of a compiled robot: workspace, singularities, force capability.

`workspace` maps the poses reachable within the strokes, the passive joints' limits and the
conditioning bounds over a grid or random samples of task coordinates (batch calls into
C); `singularity` gives the robot's own singularity measures (the emitted kernel) at poses
and along a trajectory; `force` the task wrench set of the actuators' limits and a
transmission index. docs/design.md explains the measures and their scaling.
"""

from __future__ import annotations

from .force import ForceCapability, force_capability, force_map
from .measures import MEASURES, singularity, singularity_along
from .workspace_map import WorkspaceMap, workspace

__all__ = ["MEASURES", "ForceCapability", "WorkspaceMap", "force_capability", "force_map",
           "singularity", "singularity_along", "workspace"]

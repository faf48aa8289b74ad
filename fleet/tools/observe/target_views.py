"""Several intruders in the views (paper section 6.7): each target's colour and its view channels.

With ``targets:`` every searcher sends one cloud per target filter (``Cloud.targets``) and the truth
names every target (``Truth.targets``). The views draw each filter's cloud in its target's own colour,
on channels of their own beside the robot's pooled cloud, and each target's true pose in the same
colour, so a viewer tells the two hypotheses apart at a glance:

================================================  =================  =======================================
channel                                           schema             from
================================================  =================  =======================================
``view/robot/<id>/cloud/<target>``                foxglove.PointCloud  ``Cloud.targets``: that filter's points
``view/robot/<id>/density/<target>``              foxglove.Grid      that filter's every particle per cell
``view/target/<target>/pose``                     foxglove.PoseInFrame  ``Truth.targets``: the true pose
================================================  =================  =======================================

The first target keeps the one-target red; the others take colours no robot has. A one-target run has
none of these channels.
"""

from __future__ import annotations

from collections.abc import Sequence

# the targets' colours (RGB) in config order: the one target's red first, then none of the robots' colours
TARGET_COLORS: tuple[tuple[int, int, int], ...] = (
    (214, 39, 40),  # red
    (255, 0, 255),  # magenta
    (255, 200, 0),  # gold
    (0, 0, 0),  # black
    (0, 128, 128),  # teal
)


def target_color(target_ids: Sequence[str], target_id: str) -> tuple[int, int, int]:
    """The colour of ``target_id``: its index in the config's target list picks from TARGET_COLORS."""
    i = list(target_ids).index(target_id) if target_id in target_ids else len(target_ids)
    return TARGET_COLORS[i % len(TARGET_COLORS)]


def topic_target_cloud(robot_id: str, target_id: str) -> str:
    return f"view/robot/{robot_id}/cloud/{target_id}"


def topic_target_density(robot_id: str, target_id: str) -> str:
    return f"view/robot/{robot_id}/density/{target_id}"


def topic_target_pose(target_id: str) -> str:
    return f"view/target/{target_id}/pose"

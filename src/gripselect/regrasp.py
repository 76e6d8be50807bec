"""Regrasp planning: the part's stable placements on the table as a graph.

Nodes are the stable placements (:func:`gripselect.world.stable_poses`, plus the pose
the part starts in).  Two placements are linked by a grasp valid in both (the gripper
can set the part down in one and it was, or can be, picked up in the other without
the gripper touching the table), as in the pick-and-place regrasp literature
(Tournassoud, Lozano-Pérez and Mazer 1987; Wan and Harada's regrasp graphs).  The
vise is the goal: a placement is linked to a clamp pose by a grasp valid at that
placement that hands the part over into the clamp (:func:`gripselect.handover.conflict`;
the grasp re-posed against the jaw tops when the table's poses all conflict, as
planner.py does).

:func:`shortest` returns the sequence with the fewest regrasps first, then the best
total grip score.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field

import numpy as np

from .collision import approach_boxes, gripper_boxes, lowest_z
from .geometry import compose

__all__ = ["Node", "Grasp", "Leg", "valid_at", "Graph", "MAX_PLACEMENTS", "MAX_REGRASPS"]

#: placements used as nodes (the most probable stable poses, plus the start)
MAX_PLACEMENTS = 10
#: the longest chain of regrasps searched
MAX_REGRASPS = 3


@dataclass(frozen=True, eq=False)
class Node:
    """A placement of the part on the table, with the grasp poses found there."""

    index: int
    label: str
    placement: object  # world.Placement
    probability: float | None
    plan: object  # planner.Plan with the gripper only (its grips posed at this placement)


@dataclass(frozen=True, eq=False)
class Grasp:
    """One grasp: a candidate's pose (gripper2part), its score, and where it came from."""

    candidate: int
    pose: object  # poses.GraspPose
    score: float
    origin: str  # the node label it was posed at, with "re-posed for the vise" when so

    @property
    def gripper2part(self) -> np.ndarray:
        return np.asarray(self.pose.gripper2part)


@dataclass(frozen=True, eq=False)
class Leg:
    """One grasp carrying the part from node ``start`` to node ``end`` (None: the vise)."""

    start: int
    end: int | None
    grasp: Grasp


def valid_at(part, cand, pose, placement, gripper, options, tolerances, load=None) -> tuple[str, str] | None:
    """Why this grasp pose (gripper2part) cannot pick or set down the part at this
    placement on the table, as (code, measured message); None when it can.

    Checks: the approach does not come from below; the closing axis is not along the
    table normal; every gripper box, closed, open, and open along the approach, stays
    ``options.table_clearance`` above the table; the grasp holds the part under this
    placement's gravity (with a ``load``)."""
    g2w = compose(placement.part2world, np.asarray(pose.gripper2part))
    approach = g2w[:3, 2]
    if approach[2] > math.sin(math.radians(tolerances.angular_deg)):
        return "collision_table", f"the approach comes from below the table ({math.degrees(math.asin(min(1.0, approach[2]))):.1f}° up)"
    cos = abs(float(np.asarray(cand.axis) @ np.asarray(placement.up)))
    if cos >= math.cos(math.radians(tolerances.orientation_deg)):
        return "bad_orientation", (f"the closing axis is {math.degrees(math.acos(min(1.0, cos))):.1f}° from the table "
                                   f"normal (limit {tolerances.orientation_deg:g}°)")
    low = table_clearance(gripper, pose, g2w)
    if low < options.table_clearance - 1e-6:
        return "collision_table", (f"the gripper would be {low:.2f} mm above the table (minimum "
                                   f"{options.table_clearance:g} mm)")
    if load is not None and pose.patches and all(p is not None and not p.is_empty for p in pose.patches):
        from .mechanics import holding

        force = float(pose.details.get("grip_force_N", gripper.grip_force))
        # as the posing judges it (poses.grasp_poses), with this placement's gravity
        h = holding(tuple(pose.patches), cand.contact2part, part.centroid, load.mass, friction=gripper.friction,
                    force=force, up=np.asarray(placement.up), acceleration=load.acceleration)
        if not h.holds:
            return "slips", (f"holds {h.safety:.2f}× the worst load in this placement: needs {h.force_needed:.1f} N per "
                             f"pad, the contact carries {force:.1f} N")
    return None


def table_clearance(gripper, pose, gripper2world) -> float:
    """The lowest point (mm above the table) of the gripper closed, open and open along
    the approach, at this gripper pose in the world."""
    low = math.inf
    for boxes in (gripper_boxes(gripper, pose.opening), gripper_boxes(gripper, pose.pre_opening),
                  approach_boxes(gripper, pose.pre_opening, gripper.approach)):
        low = min(low, min(lowest_z(b, gripper2world) for b in boxes))
    return low


@dataclass(eq=False)
class Graph:
    """The regrasp graph of one task (built lazily).

    nodes : the placements (node 0 is where the part starts).
    grasps_at : node → the practical grasps posed there.
    table_edge(i, k) : the best grasp valid at both placements, or None (with why in
        ``table_why``).
    goal_edge(i, clamp) : the best grasp valid at node i that hands over into the clamp
        pose, or None (with why in ``goal_why``).
    """

    part: object
    nodes: list
    grasps_at: callable
    valid: callable  # (grasp, node) -> (code, msg) | None
    handover: callable  # (grasp, node, clamp) -> (ok: bool, why | None, grasp)
    table_why: dict = field(default_factory=dict)
    goal_why: dict = field(default_factory=dict)
    _table: dict = field(default_factory=dict)
    _goal: dict = field(default_factory=dict)

    def table_edge(self, i: int, k: int) -> Grasp | None:
        key = (min(i, k), max(i, k))
        if key in self._table:
            return self._table[key]
        best = None
        first = None
        for src, dst in ((i, k), (k, i)):
            for g in self.grasps_at(src):
                why = self.valid(g, self.nodes[dst])
                if why is None:
                    if best is None or g.score > best.score + 1e-12:
                        best = g
                elif first is None:
                    first = (g, self.nodes[dst], why)
        self._table[key] = best
        if best is None:
            self.table_why[key] = first
        return best

    def goal_edge(self, i: int, clamp) -> Grasp | None:
        key = (i, clamp.key)
        if key in self._goal:
            return self._goal[key]
        best, first = self.handover(self.nodes[i], clamp)
        self._goal[key] = best
        if best is None:
            self.goal_why[key] = first
        return best

    def distances(self, limit: int = MAX_REGRASPS):
        """Dijkstra from node 0 over the table graph with the cost (regrasps, −total
        score): node → (regrasps, total score, [Leg, …])."""
        start = (0, 0.0, [])
        best = {0: start}
        heap = [(0, -0.0, 0, 0)]
        counter = 1
        while heap:
            n, neg, _, i = heapq.heappop(heap)
            cur = best[i]
            if (n, -neg) != (cur[0], cur[1]) or n >= limit:
                continue
            for k in range(len(self.nodes)):
                if k == i:
                    continue
                g = self.table_edge(i, k)
                if g is None:
                    continue
                cand = (n + 1, cur[1] + g.score, cur[2] + [Leg(i, k, g)])
                old = best.get(k)
                if old is None or (cand[0], -cand[1]) < (old[0], -old[1]):
                    best[k] = cand
                    heapq.heappush(heap, (cand[0], -cand[1], counter, k))
                    counter += 1
        return best

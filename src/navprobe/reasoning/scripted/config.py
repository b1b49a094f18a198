"""Thresholds of the scripted baseline reasoner (lengths metres, angles degrees)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ScriptedConfig:
    """Every number the scripted reasoner decides by."""

    pass_radius_m: float = 2.0  # a landmark this close to the walked path was passed
    reopen_margin_m: float = 0.5  # re-estimated beyond radius + margin: the pass is refuted
    stop_near_m: float = 1.5  # VLN stop constraint: the stop landmark this close
    objectnav_stop_m: float = 1.0  # ObjectNav stop constraint
    approach_range_m: float = 3.0  # a stop objective this close is reachable by the approach
    room_radius_m: float = 4.0  # indicators within this distance of a place name its room
    min_move_m: float = 0.5  # a move shorter than this is no move
    straight_move_m: float = 1.0  # "go straight" needs a move at least this long
    turn_tolerance_deg: float = 45.0  # a turn is +-90 / 180 deg within this tolerance
    max_rounds: int = 3  # retrieval rounds per decision the scripted executive uses
    patience: int = 6  # places a subgoal is pursued before it is abandoned
    max_attempts: int = 3  # a subgoal is not reopened beyond this attempt
    history_checked: int = 3  # resolved subgoals re-examined for contradictions
    min_sightings: int = 2  # ObjectNav verification: sightings, or
    min_score: float = 0.8  # a single sighting at least this confident
    bearing_tolerance_deg: float = 60.0  # grounding tolerances, first attempt
    landmark_tolerance_m: float = 3.0
    relaxed_bearing_deg: float = 90.0  # and when nothing fits within them
    relaxed_landmark_m: float = 6.0
    path_preference: float = 0.5  # score bonus of the longest path against bearing error
    closer_m: float = 0.5  # a waypoint this much closer to the stop landmark is worth a move
    stuck_m: float = 0.3  # two latest places this close: the agent is stuck
    backtrack_min_m: float = 1.5  # a backtrack anchor is at least this far away
    floor_patience: int = 8  # ObjectNav: places on a floor before the stairs in view are taken
    stairs_above_m: float = 0.1  # stairs whose estimated centre is this far above go up

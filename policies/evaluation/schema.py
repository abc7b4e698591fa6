"""The ``summary.json`` document of ``bert-crawl evaluate``: its version, episode statuses and
JSON schema (documented in ``docs/evaluate.md``)."""

from __future__ import annotations

from typing import Any

SCHEMA_VERSION = 2  # of summary.json; bump on incompatible changes (2: goals per course)

STATUSES = ("success", "timeout", "fall", "stop", "diverged", "crashed", "error")
"""Episode outcomes: ``success`` the course crossed (the goal distance of trunk travel reached
without a fall or a stop, :func:`policies.evaluation.records.classify`); ``timeout`` time limit
first; ``fall`` the env terminated (trunk on the ground or tilted); ``stop`` the controller
stopped with an error code; ``diverged`` the physics diverged (``info["physics_warning"]``);
``crashed`` the worker process died; ``error`` the episode raised an exception."""

FAILED_STATUSES = ("diverged", "crashed", "error")  # left out of the per-terrain means

_NUM = {"type": "number"}
_NUM_OR_NULL = {"type": ["number", "null"]}
_INT = {"type": "integer", "minimum": 0}
_EPISODE_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": [
        "terrain",
        "terrain_index",
        "episode",
        "seed",
        "env_id",
        "env_kwargs",
        "policy",
        "goal",
        "course_end",
        "status",
        "success",
        "reason",
        "distance",
        "sim_time",
        "speed",
        "liftoffs",
        "margins",
        "sm_min",
        "sm_median",
        "fall",
        "stop",
        "error_code",
        "error_name",
        "physics_warning",
        "spring_deflection_mean",
        "wall_time",
        "real_time_factor",
    ],
    "properties": {
        "terrain": {"type": "string"},
        "terrain_index": _INT,
        "episode": _INT,
        "seed": _INT,
        "env_id": {"type": "string"},
        "env_kwargs": {"type": "object", "required": ["terrain", "time_limit"]},
        "policy": {"type": "string"},
        "policy_params": {"type": "object"},  # the expert's --param, only when given
        "goal": _NUM,
        "course_end": _NUM_OR_NULL,
        "status": {"enum": list(STATUSES)},
        "success": {"type": "boolean"},
        "reason": {"type": "string"},
        "distance": _NUM_OR_NULL,
        "sim_time": _NUM_OR_NULL,
        "speed": _NUM_OR_NULL,
        "liftoffs": _INT,
        "margins": {"type": "array", "items": _NUM},
        "sm_min": _NUM_OR_NULL,
        "sm_median": _NUM_OR_NULL,
        "other_losses": _INT,
        "other_sm_min": _NUM_OR_NULL,
        "shank_contacts": _INT,
        "fall": {"type": "boolean"},
        "stop": {"type": "boolean"},
        "error_code": {"type": "integer"},
        "error_name": {"type": "string"},
        "physics_warning": {"type": "boolean"},
        "spring_deflection_mean": _NUM_OR_NULL,
        "gait_steps": _INT,
        "reward": _NUM_OR_NULL,
        "wall_time": _NUM_OR_NULL,
        "real_time_factor": _NUM_OR_NULL,
        "trajectory": {"type": ["string", "null"]},
        "video": {"type": ["string", "null"]},
    },
}
_TERRAIN_SCHEMA: dict[str, Any] = {
    "type": "object",
    "required": [
        "name",
        "index",
        "spec",
        "goal",
        "course_end",
        "episodes",
        "successes",
        "success_rate",
        "distance_mean",
        "speed_mean",
        "sm_min",
        "sm_median",
        "falls",
        "stops",
        "stop_errors",
        "failures",
        "spring_deflection_mean",
        "wall_time_mean",
        "real_time_factor_mean",
    ],
    "properties": {
        "name": {"type": "string"},
        "index": _INT,
        "spec": {"type": "object", "required": ["kind"]},
        "goal": _NUM,
        "course_end": _NUM,
        "episodes": _INT,
        "successes": _INT,
        "success_rate": _NUM_OR_NULL,
        "distance_mean": _NUM_OR_NULL,
        "speed_mean": _NUM_OR_NULL,
        "sm_min": _NUM_OR_NULL,
        "sm_median": _NUM_OR_NULL,
        "other_losses": _INT,
        "other_sm_min": _NUM_OR_NULL,
        "shank_contacts": _INT,
        "falls": _INT,
        "stops": _INT,
        "stop_errors": {"type": "object", "additionalProperties": _INT},
        "failures": _INT,
        "spring_deflection_mean": _NUM_OR_NULL,
        "wall_time_mean": _NUM_OR_NULL,
        "real_time_factor_mean": _NUM_OR_NULL,
    },
}
SUMMARY_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "bert-crawl evaluate summary.json",
    "type": "object",
    "required": ["schema_version", "config", "execution", "complete", "terrains", "episodes"],
    "properties": {
        "schema_version": {"const": SCHEMA_VERSION},
        "config": {
            "type": "object",
            "required": [
                "suite",
                "policy",
                "env_id",
                "env_kwargs",
                "episodes",
                "seed",
                "time_limit",
                "goal",
                "specs",
            ],
            "properties": {
                "suite": {"type": "string"},
                "policy": {"type": "string"},
                "policy_params": {"type": "object"},
                "env_id": {"type": "string"},
                "env_kwargs": {"type": "object"},
                "episodes": _INT,
                "seed": _INT,
                "time_limit": _NUM,
                "goal": _NUM_OR_NULL,
                "specs": {"type": "array", "items": {"type": "object", "required": ["kind"]}},
            },
        },
        "execution": {
            "type": "object",
            "required": ["backend", "workers", "wall_time"],
            "properties": {
                "backend": {"enum": ["serial", "processes", "ray"]},
                "workers": _INT,
                "wall_time": _NUM,
            },
        },
        "complete": {"type": "boolean"},
        "terrains": {"type": "array", "items": _TERRAIN_SCHEMA},
        "episodes": {"type": "array", "items": _EPISODE_SCHEMA},
    },
}
"""JSON schema (draft 2020-12) of ``summary.json``; see ``docs/evaluate.md``."""

WALL_TIME_FIELDS = ("wall_time", "real_time_factor", "wall_time_mean", "real_time_factor_mean")
"""Fields that depend on the machine, not on the simulation (ignore them when comparing runs)."""

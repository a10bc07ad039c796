"""Steering by direction, measured: does the character turn the way it was told? (pure functions)

For a model fitted with ``--auto-labels heading:N`` (:mod:`mimic.inputs.steering`), every command
is a turn class: "left" (+1), "straight" (0), "right" (-1), possibly combined with a speed class.
After each command change the output's root heading ψ (radians, unwrapped, positive = left turn)
is followed until the next change (or the end):

* ``heading_change_deg``: ψ at the last frame of the window minus ψ at the command frame;
* ``heading_change_after_reached_deg``: the same from the first frame showing the requested label
  (None if it was never shown);
* ``right_sign``: for a turn command, whether ``heading_change_deg`` has the command's sign
  (straight commands have no sign to get right; their mean turn rate is reported instead).

The summary gives, over the turn commands, the share with the right sign (from the command and from
reaching it) and, per class, the mean turn rate.
"""
from __future__ import annotations

import numpy as np

from ..inputs.steering import turn_sign
from ..ops import rotations as rot
from .metrics import command_latencies

__all__ = ["root_heading", "heading_response"]


def root_heading(root_rotations: np.ndarray, up_matrix: np.ndarray) -> np.ndarray:
    """Unwrapped heading (radians) of root world rotations (T, 3, 3) given in file axes.

    ``up_matrix`` maps file coordinates to Y-up (:func:`mimic.ops.skeleton.up_matrix`).
    """
    C = np.asarray(up_matrix, dtype=np.float64)
    return np.unwrap(rot.heading_angle(C @ np.asarray(root_rotations, dtype=np.float64) @ C.T))


def heading_response(heading: np.ndarray, command: np.ndarray, label: np.ndarray, label_names: list[str],
                     fps: float) -> dict | None:
    """Heading change after each turn command (see the module docstring); None if no label is a turn class.

    Parameters
    ----------
    heading : ndarray of shape (T,)
        Unwrapped output root heading, radians (positive = left).
    command, label : ndarray of shape (T,)
        Requested and shown label ids per output frame (the timeline's).
    label_names : list of str
    fps : float
    """
    signs = [turn_sign(n) for n in label_names]
    if all(s is None for s in signs):
        return None
    psi = np.asarray(heading, dtype=np.float64)
    T = len(psi)
    per = []
    for d in command_latencies(command, label, fps):
        s = signs[d["label"]]
        if s is None:
            continue
        f = d["frame"]
        stop = min(T, f + int(round(d["window_s"] * fps)))
        if stop - f < 2:
            continue
        change = float(np.degrees(psi[stop - 1] - psi[f]))
        after = None
        if d["latency_frames"] is not None and f + d["latency_frames"] < stop - 1:
            after = float(np.degrees(psi[stop - 1] - psi[f + d["latency_frames"]]))
        per.append({"time_s": d["time_s"], "label": label_names[d["label"]], "sign": s,
                    "window_s": (stop - 1 - f) / fps, "latency_s": d["latency_s"],
                    "heading_change_deg": change, "turn_rate_deg_s": change / ((stop - 1 - f) / fps),
                    "heading_change_after_reached_deg": after,
                    "right_sign": None if s == 0 else bool(np.sign(change) == s)})
    turns = [p for p in per if p["sign"] != 0]
    reached = [p for p in turns if p["heading_change_after_reached_deg"] is not None]
    by_class: dict[str, list[float]] = {}
    for p in per:
        by_class.setdefault(p["label"], []).append(p["turn_rate_deg_s"])
    return {
        "commands": len(per), "turn_commands": len(turns),
        "right_sign_share": (sum(p["right_sign"] for p in turns) / len(turns)) if turns else None,
        "right_sign_after_reached_share": (sum(np.sign(p["heading_change_after_reached_deg"]) == p["sign"]
                                               for p in reached) / len(reached)) if reached else None,
        "mean_turn_rate_deg_s": {k: float(np.mean(v)) for k, v in by_class.items()},
        "per_command": per,
    }

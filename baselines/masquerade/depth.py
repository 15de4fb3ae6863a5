"""Stage 1b, depth: where along its lines of sight an estimated hand is.

PnP of MediaPipe's metric landmarks places a hand's pixels well (4 px mean keypoint error on sim-h2r/train) but its
distance from the camera poorly: per frame the distance is 15% short on average with a log standard deviation
of 0.13 (about 11 cm at the sim cameras' 0.9 m), and PnP of the hand's rigid palm alone does worse (0.17:
the 2-D error on a 6 cm palm). A fixed bias cannot remove frame-to-frame noise, so the hand is placed in four
steps, each moving every keypoint of a frame along its line of sight (``cam + s (p - cam)``: the pixels, and so
the hand the composite replaces, are unchanged):

1. **scale**: the fitted median bias per camera kind (still or moving);
2. **smooth**: the distance over ``smooth_frames`` frames (a running median, then a running mean): a hand moves
   smoothly, PnP's error does not;
3. **floor**: no keypoint below the support surface + the task's ``floor_m`` (the lowest a hand reaches in the
   train clips): a hand does not pass through the counter;
4. **anchor**: at the closing frame (the task's aperture rule on the smoothed hand), the hand is at the object,
   whose grasp height above the surface the task fixes (``grasp_height_m``, from the train clips' recorded
   closes): the clip's hand is scaled about the camera so that its grip point is at that height then.

Steps 3 and 4 need the support surface's height in the world frame: known for the sim kitchen (the counter top,
as for the occlusion of the composite), unknown for a real split, where only steps 1-2 run; what ran is recorded
(``describe``) in the pipeline's diagnostics. The priors are fitted on train splits only (``calibrate``).
Measured on held-out sim-h2r/train clips (grip-point error against the ground-truth hand): all frames 13.8 cm
with the scale alone, 9.5 cm after smoothing and the floor; at the recorded close 13.0 cm, 2.8 cm with the anchor
on grab_cup, pick_place and pull_plate (``benchmarks/masquerade_depth.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter, uniform_filter1d

from h2r_bench.baselines.masquerade.retarget import closed_from_aperture, midpoints_and_apertures, transitions

SMOOTH_FRAMES = 9


@dataclass(frozen=True)
class DepthPrior:
    """One task's depth prior (metres above the support surface) and the closing rule that finds its anchor frame."""

    grasp_height_m: float | None  # the grip point's height at the close; None: no anchor (the pooled entry)
    floor_m: float  # the lowest a keypoint goes
    close_below_m: float  # thumb-index aperture of the smoothed hand below which it has closed ...
    shift_frames: int  # ... that many frames earlier

    @classmethod
    def from_json(cls, e: dict) -> DepthPrior:
        height = e.get("grasp_height_m")
        return cls(None if height is None else float(height), float(e["floor_m"]), float(e["close_below_m"]),
                   int(e["shift_frames"]))

    def to_json(self) -> dict:
        return {"grasp_height_m": None if self.grasp_height_m is None else round(self.grasp_height_m, 4),
                "floor_m": round(self.floor_m, 4), "close_below_m": self.close_below_m, "shift_frames": self.shift_frames}


def along_sight(kp3d: np.ndarray, cam_pos: np.ndarray, scale) -> np.ndarray:
    """Points moved along their lines of sight: ``cam + scale (p - cam)`` per frame (``scale`` a number or (T,))."""
    scale = np.broadcast_to(np.asarray(scale, float), (len(kp3d),))
    return cam_pos[:, None] + scale[:, None, None] * (kp3d - cam_pos[:, None])


def smooth_distance(kp3d: np.ndarray, cam_pos: np.ndarray, frames: int = SMOOTH_FRAMES) -> np.ndarray:
    """Each seen frame's hand moved so its mean distance from the camera follows the clip's smoothed distance."""
    seen = np.isfinite(kp3d).all(axis=(1, 2))
    if frames <= 1 or seen.sum() < 2:
        return kp3d
    dist = np.full(len(kp3d), np.nan)
    dist[seen] = np.linalg.norm(kp3d[seen].mean(1) - cam_pos[seen], axis=1)
    t = np.arange(len(kp3d))
    filled = np.interp(t, t[seen], dist[seen])
    smooth = uniform_filter1d(median_filter(filled, size=frames, mode="nearest"), size=frames, mode="nearest")
    return along_sight(kp3d, cam_pos, np.where(seen, smooth / np.where(seen, dist, 1.0), 1.0))


def floor(kp3d: np.ndarray, cam_pos: np.ndarray, z: float) -> tuple[np.ndarray, int]:
    """Frames whose lowest keypoint is below ``z`` moved back along the line of sight to it; (points, frames moved)."""
    out = kp3d.copy()
    low = np.nanmin(np.where(np.isfinite(kp3d[..., 2]), kp3d[..., 2], np.inf), axis=1)
    moved = 0
    for t in np.flatnonzero(np.isfinite(low) & (low < z)):
        lowest = kp3d[t, int(np.argmin(kp3d[t, :, 2]))]
        if cam_pos[t, 2] - lowest[2] > 1e-6:  # a camera above the point: the line of sight meets the plane
            out[t] = along_sight(kp3d[t:t + 1], cam_pos[t:t + 1], (cam_pos[t, 2] - z) / (cam_pos[t, 2] - lowest[2]))[0]
            moved += 1
    return out, moved


def anchor_frame(kp3d: np.ndarray, prior: DepthPrior) -> int | None:
    """The closing frame by the prior's aperture rule, or None when the hand never closes."""
    seen = np.isfinite(kp3d).all(axis=(1, 2))
    _, aperture = midpoints_and_apertures(kp3d)
    closed = closed_from_aperture(np.where(seen, aperture, np.inf), prior.close_below_m, prior.shift_frames)
    close, _ = transitions(closed & seen)
    return close


def anchor(kp3d: np.ndarray, cam_pos: np.ndarray, frame: int, z: float) -> tuple[np.ndarray, float]:
    """The clip scaled about the camera so the grip point (thumb-index midpoint) at ``frame`` is at height ``z``;
    (points, scale). Scale 1 when the line of sight there does not meet the plane."""
    mid, _ = midpoints_and_apertures(kp3d)
    if not np.isfinite(mid[frame]).all() or cam_pos[frame, 2] - mid[frame, 2] <= 1e-3 or cam_pos[frame, 2] <= z:
        return kp3d, 1.0
    scale = float(np.clip((cam_pos[frame, 2] - z) / (cam_pos[frame, 2] - mid[frame, 2]), 0.5, 2.0))
    return along_sight(kp3d, cam_pos, scale), scale


def place_hand(kp3d: np.ndarray, cam_pos: np.ndarray, scale: float, prior: DepthPrior | None = None,
               surface_z: float | None = None, smooth_frames: int = SMOOTH_FRAMES) -> tuple[np.ndarray, dict]:
    """The four steps of the module docstring; (points, what ran: scale, smoothing, frames floored, anchor frame and scale)."""
    out = smooth_distance(along_sight(kp3d, cam_pos, scale), cam_pos, smooth_frames)
    record: dict = {"scale": scale, "smooth_frames": smooth_frames, "floored_frames": 0, "anchor_frame": None,
                    "anchor_scale": 1.0, "surface_z": surface_z}
    if prior is None or surface_z is None:
        return out, record
    frame = anchor_frame(out, prior) if prior.grasp_height_m is not None else None
    if frame is not None:
        out, record["anchor_scale"] = anchor(out, cam_pos, frame, surface_z + prior.grasp_height_m)
        record["anchor_frame"] = frame
    out, record["floored_frames"] = floor(out, cam_pos, surface_z + prior.floor_m)
    return out, record


def describe(record: dict) -> str:
    """One line for the diagnostics: which steps ran."""
    parts = [f"scale {record['scale']:.3f}", f"smoothed over {record['smooth_frames']} frames"]
    if record["surface_z"] is None:
        return ", ".join(parts + ["no support surface known (no floor, no anchor)"])
    if record["anchor_frame"] is not None:
        parts.append(f"anchored at frame {record['anchor_frame']} (x{record['anchor_scale']:.3f})")
    else:
        parts.append("not anchored (no close seen)")
    return ", ".join(parts + [f"{record['floored_frames']} frames floored"])

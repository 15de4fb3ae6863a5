"""Stage 1, hands: 21 MediaPipe-ordered keypoints per hand and frame, in pixels and in metres (world frame).

Default: MediaPipe Hands (mediapipe 0.10.14 ships its palm detector and landmark model inside the
wheel; nothing is downloaded), in video mode. Its palm detector sees the whole frame at 192 px, where a
sim hand is about 15 px tall and often missed, so a frame without a hand is searched again in 160 px crops
(``search``; around where the hand was last seen, and over the whole frame on the first missed frame and
every ``SEARCH_GRID_EVERY``-th after): on the first 12 clips of sim-h2r/test the hand is found in 385 frames
instead of 308 (of 492), for about twice the stage's time (docs/masquerade/README.md, "The default model's hand").
Its 3-D "world landmarks" are metric but centred on
the hand; the hand's place in the scene comes from PnP of those landmarks against the image
landmarks with the clip's intrinsics, then the camera pose. ``GroundTruthHands`` reads a sim
split's labels instead (the ``masquerade-gt-pose`` ceiling). A heavier estimator (HaMeR, WiLoR,
ViTPose) plugs in as ``hands=module:Class`` with the same ``__call__`` signature.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from h2r_bench.calibration import Calibration, MJ_FROM_CV
from h2r_bench.errors import ModelError

SIDES = ("right", "left")
SEARCH_CROP = 160  # px: the square crops a missed hand is looked for in
SEARCH_GRID_EVERY = 4  # while the hand stays lost, the whole frame is searched every this many frames (else near it)


@dataclass
class HandTrack:
    """One hand over a clip: ``kp2d`` (T, 21, 2) px, ``kp3d`` (T, 21, 3) world metres, NaN where not seen."""

    side: str
    kp2d: np.ndarray
    kp3d: np.ndarray
    score: np.ndarray  # (T,) detection confidence, 0 where not seen
    relabelled: int = 0  # frames whose handedness label was overruled (one hand seen under both labels)

    @property
    def present(self) -> np.ndarray:
        return np.isfinite(self.kp3d[:, 0, 0]) & np.isfinite(self.kp2d[:, 0, 0])

    @classmethod
    def empty(cls, side: str, num_frames: int) -> HandTrack:
        nan = np.full((num_frames, 21), np.nan)
        return cls(side, np.stack([nan, nan], -1), np.stack([nan, nan, nan], -1), np.zeros(num_frames))


def lift_to_world(world_landmarks: np.ndarray, image_points: np.ndarray, calib: Calibration, cam_to_world: np.ndarray) -> np.ndarray | None:
    """World positions (21, 3) of a hand from its metric hand-centred landmarks and pixels (PnP), or None."""
    import cv2

    ok, rvec, tvec = cv2.solvePnP(world_landmarks.astype(np.float64), image_points.astype(np.float64), calib.matrix(), None,
                                  flags=cv2.SOLVEPNP_SQPNP)
    if not ok or tvec[2, 0] <= 0.05:
        return None
    rot, _ = cv2.Rodrigues(rvec)
    cam = world_landmarks @ rot.T + tvec[:, 0]
    return cam @ cam_to_world[:3, :3].T + cam_to_world[:3, 3]


# The lines mediapipe 0.10.14 prints on every run: absl INFO/WARNING lines ("W0000 00:00:1797858088.27 20055
# inference_feedback_manager.cc:114] ..."), absl's note before its logging starts, TFLite's XNNPACK line.
MEDIAPIPE_NOISE = re.compile(r"^(?:[IW]\d{4} \d\d:\d\d:[\d.]+ +\d+ [\w.]+:\d+\] "
                             r"|WARNING: All log messages before absl::InitializeLog\(\) is called"
                             r"|INFO: Created TensorFlow Lite XNNPACK delegate)")


class MediaPipeHands:
    """MediaPipe Hands (legacy solutions API, video mode); handedness corrected for a non-mirrored camera."""

    name = "mediapipe"

    def __init__(self, min_detection_confidence: float = 0.3, min_tracking_confidence: float = 0.3, mirrored: bool = False,
                 search: bool = True):
        try:
            import mediapipe  # noqa: F401
        except ImportError as err:
            raise ModelError("masquerade: the hand stage needs mediapipe 0.10.14 (`pip install mediapipe==0.10.14`; "
                             "1.x no longer ships the hand models); or pass --model-arg hands=module:Class") from err
        self.det, self.track, self.mirrored, self.search = min_detection_confidence, min_tracking_confidence, mirrored, search

    def __call__(self, video: np.ndarray, calib: Calibration, privileged: dict | None = None) -> dict[str, HandTrack]:
        import warnings

        from h2r_bench.logs import native_stderr_filtered

        # mediapipe's C++ graph logs INFO/WARNING lines to stderr (no environment variable or flag of its Python API
        # reaches them: GLOG_minloglevel and TF_CPP_MIN_LOG_LEVEL were tried) and its protobuf use warns; held back
        # and dropped here, its errors still printed
        with native_stderr_filtered(MEDIAPIPE_NOISE), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r"SymbolDatabase\.GetPrototype\(\) is deprecated")
            return self._track(video, calib)

    def _track(self, video: np.ndarray, calib: Calibration) -> dict[str, HandTrack]:
        import mediapipe as mp

        num, height, width = video.shape[:3]
        tracks = {s: HandTrack.empty(s, num) for s in SIDES}
        poses = calib.poses(num)
        solution = mp.solutions.hands.Hands
        with solution(static_image_mode=False, max_num_hands=2, model_complexity=1, min_detection_confidence=self.det,
                      min_tracking_confidence=self.track) as hands, \
                solution(static_image_mode=True, max_num_hands=1, model_complexity=1,
                         min_detection_confidence=self.det) as crops:
            last, missed = None, 0  # the centre (x, y) of the hand last seen, in pixels; frames missed since
            for t, frame in enumerate(video):
                found = self._add(hands.process(np.ascontiguousarray(frame)), (0, 0, width, height), tracks, t, calib,
                                  poses[t])
                if found is None and self.search:
                    found = self._search(crops, frame, last, missed % SEARCH_GRID_EVERY == 0, tracks, t, calib, poses[t])
                last, missed = (found, 0) if found is not None else (last, missed + 1)
        return merge_single_hand(tracks)

    def _search(self, crops, frame: np.ndarray, last, grid: bool, tracks, t: int, calib: Calibration, pose: np.ndarray):
        """A hand the full frame missed, looked for in square crops (the palm detector sees the whole input at 192 px,
        where a sim hand is 15 px tall): first around where it was last seen, then (``grid``) over the frame."""
        height, width = frame.shape[:2]
        size = min(SEARCH_CROP, height, width)
        starts = []
        if last is not None:
            starts.append((int(np.clip(last[0] - size / 2, 0, width - size)), int(np.clip(last[1] - size / 2, 0, height - size))))
        rows = max(1, int(np.ceil(height / (0.75 * size)))) if height > size else 1
        cols = max(1, int(np.ceil(width / (0.75 * size)))) if width > size else 1
        if grid or last is None:
            starts += [(int(x), int(y)) for y in np.linspace(0, height - size, rows) for x in np.linspace(0, width - size, cols)]
        for x, y in starts:
            found = self._add(crops.process(np.ascontiguousarray(frame[y:y + size, x:x + size])), (x, y, size, size),
                              tracks, t, calib, pose)
            if found is not None:
                return found
        return None

    def _add(self, result, box, tracks, t: int, calib: Calibration, pose: np.ndarray):
        """Store the hands of one MediaPipe result (its landmarks normalised to ``box`` = x, y, w, h of the frame);
        returns the centre of the last one stored, or None."""
        if not result.multi_hand_landmarks:
            return None
        x0, y0, bw, bh = box
        found = None
        for lms, world, handed in zip(result.multi_hand_landmarks, result.multi_hand_world_landmarks,
                                      result.multi_handedness, strict=True):
            label = handed.classification[0].label.lower()
            score = handed.classification[0].score
            # MediaPipe labels hands as if the image were mirrored (a selfie camera)
            side = label if self.mirrored else ("left" if label == "right" else "right")
            tr = tracks[side]
            if score <= tr.score[t]:
                continue
            px = np.array([[x0 + p.x * bw, y0 + p.y * bh] for p in lms.landmark])
            metric = np.array([[p.x, p.y, p.z] for p in world.landmark])
            kp3d = lift_to_world(metric, px, calib, pose)
            if kp3d is None:
                continue
            tr.kp2d[t], tr.kp3d[t], tr.score[t] = px, kp3d, score
            found = px.mean(0)
        return found


def merge_single_hand(tracks: dict[str, HandTrack]) -> dict[str, HandTrack]:
    """Two labels never seen in the same frame are one hand whose handedness flickers: keep the majority label."""
    right, left = tracks["right"], tracks["left"]
    if not right.present.any() or not left.present.any() or (right.present & left.present).any():
        return tracks
    keep, drop = (right, left) if right.present.sum() >= left.present.sum() else (left, right)
    moved = drop.present
    keep.kp2d[moved], keep.kp3d[moved], keep.score[moved] = drop.kp2d[moved], drop.kp3d[moved], drop.score[moved]
    keep.relabelled = int(moved.sum())
    return {keep.side: keep, drop.side: HandTrack.empty(drop.side, len(moved))}


class GroundTruthHands:
    """The split's labels: ``hand_keypoints`` (T, 2, 21, 3) world (slot 0 right, 1 left; zeros = absent)."""

    name = "gt"

    def __call__(self, video: np.ndarray, calib: Calibration, privileged: dict | None = None) -> dict[str, HandTrack]:
        if not privileged or "hand_keypoints" not in privileged:
            raise ModelError("masquerade-gt-pose needs the split's hand_keypoints (a sim split; run it with the "
                             "privileged labels it declares)")
        kp = np.asarray(privileged["hand_keypoints"], dtype=np.float64)
        num = len(video)
        pos, mat = calib.mujoco_poses(num)
        tracks = {}
        for slot, side in enumerate(SIDES):
            tr = HandTrack.empty(side, num)
            seen = np.abs(kp[:, slot]).sum(axis=(1, 2)) > 0
            if seen.any():
                from h2r_bench.envs.camera import project

                px = project(kp[:, slot], pos[:, None], mat[:, None], calib.fovy_deg, calib.width, calib.height)
                tr.kp3d[seen], tr.kp2d[seen], tr.score[seen] = kp[seen, slot], px[seen], 1.0
            tracks[side] = tr
        return tracks


def camera_points(points: np.ndarray, cam_to_world: np.ndarray) -> np.ndarray:
    """World points -> OpenCV camera coordinates."""
    return (points - cam_to_world[:3, 3]) @ cam_to_world[:3, :3]


__all__ = ["SIDES", "HandTrack", "MediaPipeHands", "GroundTruthHands", "lift_to_world", "camera_points", "MJ_FROM_CV"]


def keep_known_arms(tracks: dict[str, HandTrack], sides: set[str]) -> tuple[dict[str, HandTrack], int]:
    """Only hands with a robot base get an arm: another label's frames move to a known side where it is free.

    Returns the tracks and the number of frames whose extra hand was dropped (a second detection
    while the known hand is seen: counted, never rendered at an invented base).
    """
    dropped = 0
    for side in [s for s in tracks if s not in sides]:
        extra = tracks[side]
        for target in sorted(sides):
            keep = tracks.setdefault(target, HandTrack.empty(target, len(extra.score)))
            free = extra.present & ~keep.present
            keep.kp2d[free], keep.kp3d[free], keep.score[free] = extra.kp2d[free], extra.kp3d[free], extra.score[free]
            keep.relabelled += int(free.sum())
            extra.kp2d[free], extra.kp3d[free], extra.score[free] = np.nan, np.nan, 0.0
        dropped += int(extra.present.sum())
        tracks[side] = HandTrack.empty(side, len(extra.score))
    return tracks, dropped


def for_known_arms(tracks: dict[str, HandTrack], calib: Calibration) -> tuple[dict[str, HandTrack], int]:
    """``keep_known_arms`` with the sides the calibration says have a robot (all tracks kept when it does not say)."""
    if "robot_bases" not in calib.defaults and calib.robot_bases:
        return keep_known_arms(tracks, set(calib.robot_bases))
    return tracks, 0

"""Masquerade: the rendering-only Human2Robot baseline, and the stages ``h2r-bench synth`` reuses.

Stages, each a module with a CPU default and a hook for a heavier model (``pipeline.resolve_stage``):

* ``hands``     MediaPipe Hands keypoints, lifted to metres by PnP with the clip's intrinsics
* ``segment``   hand + forearm mask (keypoint hull + forearm band, GrabCut refinement, dilation)
* ``inpaint``   temporal background fill (frames aligned when the camera moves) + OpenCV inpainting
* ``retarget``  grip-site pose and opening from the thumb and index finger; smoothing, carry-forward
* ``track``     the sim world's Panda driven to the targets (IK + computed torque), reach and error checks
* ``composite`` the arm rendered alone with the clip's camera, pasted through MuJoCo's segmentation mask
* ``pipeline``  the stages in order, with per-clip diagnostics; ``model`` wraps it as ``masquerade`` /
  ``masquerade-gt-pose``
"""

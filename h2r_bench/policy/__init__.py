"""Video-to-policy: read a robot video's gripper trajectory and execute it in ``H2R-Kitchen-v0``.

* ``net``         ``KeypointNet``, a small fully convolutional net: one robot frame -> the Panda's keypoints
* ``kinematics``  the Panda's keypoints by forward kinematics, their projection, the fit back to joint angles
* ``grip``        ``GripNet``: the finger opening read from a full-resolution crop around the fitted gripper
* ``estimator``   ``KeypointEstimator``: shipped weights, a video + its camera -> ``Trajectory`` -> the env's actions
* ``train``       trains ``KeypointNet`` on a sim split's renders and recorded joint angles / cameras
* ``train_grip``  trains ``GripNet`` on top of a trained ``KeypointNet``; writes both into one weights file
* ``execute``     runs a predictions folder through the env: per-clip success, tracking error, ``exec_sr``

Importing this package is cheap; torch, MuJoCo and Gymnasium load inside the functions that need them.
"""

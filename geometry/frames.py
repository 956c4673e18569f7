"""The coordinate frames of LaneMap, defined once.

::

    camera (optical)             ego (the paper's "ground" frame)      image
          z (forward)                  z (up)                           +------> u
         /                             |   y (forward, driving)        |
        +------> x (right)             |  /                            |
        |                              | /                             v v
        v y (down)                     +------> x (right)
                                      origin on the road directly below the camera

    world: WGS84 longitude / latitude / ellipsoidal height for storage and the API, and a local
    ENU frame (x east, y north, z up, metres) anchored at a reference fix for computation.

OpenLane writes its per-frame lane points and extrinsics in the Waymo camera convention
(x forward, y left, z up); ``geometry.openlane`` converts those.

Transforms are 4x4 matrices named ``T_dst_from_src`` so that composition reads right to left:
``T_world_from_cam = T_world_from_ego @ T_ego_from_cam``.
"""

from __future__ import annotations

import numpy as np

#: Rotation of a level camera (optical axis along ego +y, no pitch/roll/yaw) into the ego frame.
#: Columns are the camera's x (right), y (down) and z (forward) axes written in ego coordinates.
R_EGO_FROM_LEVEL_CAM = np.array(
    [
        [1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.0, -1.0, 0.0],
    ]
)

#: Rotation from the camera (optical) convention into the Waymo/OpenLane camera convention
#: (x forward, y left, z up).
R_OPENLANE_CAM_FROM_CAM = np.array(
    [
        [0.0, 0.0, 1.0],
        [-1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
    ]
)

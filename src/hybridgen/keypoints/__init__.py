"""Task-relevant keypoints (paper Sec. 3.4): CLIP relevance or instance masks -> numbered 3-D points.

Keypoint 0 is the end-effector; every other keypoint is bound to the MuJoCo body it
lies on, so it follows its object in new scenes. :class:`Keypoint` is the one keypoint
type; :mod:`.serialize` reads and writes its JSON form. torch / open_clip are only imported
when the CLIP source is used.
"""

from .annotate import annotate, heatmap_image, save_png
from .binding import Detection, KeypointSet, positions_at_state, positions_from_poses, world_positions
from .camera import CameraParams, backproject, camera_from_mujoco, intrinsics_from_fovy, project
from .extract import ProposalResult, extract_from_env, propose_keypoints, task_object_ids
from .keypoint import END_EFFECTOR, Keypoint, env_poses, world_points
from .proposal import ProposalConfig
from .relevance import DenseEncoder, OpenClipDense, parse_clip_spec, relevance_heatmap
from .scene import MujocoViewer, Observation, observe_env
from .serialize import read_keypoints, read_proposal, write_keypoints

__all__ = [
    "END_EFFECTOR", "CameraParams", "DenseEncoder", "Detection", "Keypoint", "KeypointSet", "MujocoViewer",
    "Observation", "OpenClipDense", "ProposalConfig", "ProposalResult", "annotate", "backproject",
    "camera_from_mujoco", "env_poses", "extract_from_env", "heatmap_image", "intrinsics_from_fovy", "observe_env",
    "parse_clip_spec", "positions_at_state", "positions_from_poses", "project", "propose_keypoints",
    "read_keypoints", "read_proposal", "relevance_heatmap", "save_png", "task_object_ids", "world_points",
    "world_positions", "write_keypoints",
]

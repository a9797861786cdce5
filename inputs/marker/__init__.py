"""ArUco marker input: detection, planar pose with its ambiguity, a synthetic camera, a driver.

`inputs.marker.driver` registers the input kind "marker"; `inputs.marker.corners` the kind
"marker-corners" (file format "marker-corners": recorded corners, poses re-run on replay).
"""

from inputs.marker.camera import CameraModel, load_camera, save_camera
from inputs.marker.corners import (
    CornersFrame,
    CornersHeader,
    CornersObserver,
    CornersRejected,
    MarkerCornersConfig,
    MarkerCornersDriver,
    MarkerCornersWriter,
    corners_frame_from_json,
    corners_frame_to_json,
    corners_header_json,
)
from inputs.marker.detect import MarkerDetector, dictionary_names, get_dictionary
from inputs.marker.driver import MarkerDriver, MarkerSourceConfig
from inputs.marker.pose import (
    PoseSolution,
    PoseTracker,
    TrackedPose,
    estimate_pose,
    marker_object_points_m,
    rotation_angle_deg,
)
from inputs.marker.render import RenderConfig, project_corners_px, render_marker

__all__ = [
    "CameraModel",
    "CornersFrame",
    "CornersHeader",
    "CornersObserver",
    "CornersRejected",
    "MarkerCornersConfig",
    "MarkerCornersDriver",
    "MarkerCornersWriter",
    "MarkerDetector",
    "MarkerDriver",
    "MarkerSourceConfig",
    "PoseSolution",
    "PoseTracker",
    "RenderConfig",
    "TrackedPose",
    "corners_frame_from_json",
    "corners_frame_to_json",
    "corners_header_json",
    "dictionary_names",
    "estimate_pose",
    "get_dictionary",
    "load_camera",
    "marker_object_points_m",
    "project_corners_px",
    "render_marker",
    "rotation_angle_deg",
    "save_camera",
]

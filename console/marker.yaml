# The shipped marker decoder configuration (paper 2.4.3, eqs. 6-8; 2.5.2).
#
# Each frame the followed marker's pose is compared with a neutral pose: the status byte
# S = (s_x, s_y, s_z, s_pitch, s_roll, s_yaw) has each flag +1 / 0 / -1 as that component
# of the move is at least +threshold / in between / at most -threshold. Translations are
# in the camera frame (x right, y down, z away from the camera); rotations are about the
# marker's own neutral axes (pitch: x, yaw: y, roll: z, the marker normal). Exactly one
# non-zero flag is a command (x+, x-, ..., yaw-); two or more at once match nothing.

# The marker to follow; null follows the lowest id in view (and, once its neutral pose is
# captured, keeps following that marker until the neutral is captured again).
marker_id: null

# A translation of at least this much from the neutral pose sets s_x, s_y or s_z [mm].
translation_threshold_mm: 20
# A rotation of at least this much about a neutral marker axis sets its flag [deg].
rotation_threshold_deg: 20

# The neutral pose is captured once the marker has stayed within these bounds of where
# it was `still_frames` frames before (re-captured on request from the GUI).
neutral:
  still_frames: 15
  still_translation_mm: 3
  still_rotation_deg: 3

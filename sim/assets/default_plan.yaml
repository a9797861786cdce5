# Navigation plan: a phantom placed in the robot base frame and the needle paths in it.
#
# Layout (all lengths in metres, angles in degrees):
#   name: <string>                      plan name
#   phantom:
#     shape: ellipsoid | box
#     size_m: [sx, sy, sz]              semi-axes (ellipsoid) or half sizes (box), > 0
#     T_base_phantom:                   phantom pose in the robot base frame
#       translation_m: [x, y, z]
#       rpy_deg: [roll, pitch, yaw]     fixed axes, R = Rz(yaw) Ry(pitch) Rx(roll);
#                                       or instead  rotation: [[...], [...], [...]]  (3x3, proper)
#   targets:                            ordered; names unique
#     - name: <string>
#       entry_m: [x, y, z]              phantom frame, on or near the surface
#       target_m: [x, y, z]             phantom frame, inside; must differ from entry
#
# This default sits in front of the robot, resting on the table (table top at z = 0.05 m):
# with the needle held pointing straight down (as at home, tip at about (0.307, 0,
# 0.39) m) the tip reaches every entry and target by axis-aligned translations alone,
# well inside the workspace. Targets lie 5-10 cm apart; each entry->target line is
# tilted 0-12 degrees from vertical, so aligning the needle needs a small rotation.
name: default
phantom:
  shape: ellipsoid
  size_m: [0.09, 0.11, 0.07]
  T_base_phantom:
    translation_m: [0.50, 0.00, 0.12]
    rpy_deg: [0, 0, 0]
targets:
  - name: T1          # straight down through the crown
    entry_m: [0.0, 0.0, 0.07]
    target_m: [0.0, 0.0, -0.01]
  - name: T2          # 10 deg
    entry_m: [0.0491, 0.0333, 0.0547]
    target_m: [0.04, 0.03, 0.0]
  - name: T3          # 12 deg
    entry_m: [-0.0249, 0.026, 0.0652]
    target_m: [-0.03, 0.04, -0.005]
  - name: T4          # 8 deg
    entry_m: [0.0154, -0.0371, 0.0648]
    target_m: [0.02, -0.045, 0.0]

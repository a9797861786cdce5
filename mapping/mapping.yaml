# Mapping from engaged commands to needle-tip motion.
coarse:
  # Paper 2.5.3: gestures move the tip at 0.5 m/s in the robot base frame.
  speed_m_s: 0.5
  # Ramps: up at accel, down at decel once the command releases. The robot keeps its joints
  # under 60 % of their acceleration limits, which allows about 1.5 m/s² at the tip over
  # the workspace, so both are 1.5 m/s²: a stop from full speed takes 0.33 s and 83 mm.
  accel_m_s2: 1.5
  decel_m_s2: 1.5
  frame: base
  directions:
    forward:  [1, 0, 0]
    backward: [-1, 0, 0]
    left:     [0, 1, 0]
    right:    [0, -1, 0]
    up:       [0, 0, 1]
    down:     [0, 0, -1]

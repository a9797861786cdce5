# Mapping from engaged commands to needle-tip motion.
coarse:
  # Paper 2.5.3: gestures move the tip at 0.5 m/s in the robot base frame.
  speed_m_s: 0.5
  # Ramps: up at accel, down at decel once the command releases. The robot keeps its joints
  # under 55 % of their acceleration limits, which allows about 1.5 m/s² at the tip over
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

# Fine mapping (paper 2.5.3, Fig. 7): 12 commands in the tool frame (z along the needle
# toward its tip); rotations turn the needle about its tip. Figures measured on the
# simulated robot (sim.robot.NeedleHolder, default config), fed 60 Hz frames like a session.
fine:
  # Jog by default: a continuous move released after a planned distance with a 0.25 s
  # human reaction delay overshoots by 30.0 mm at 0.1 m/s (5.7 mm even with no delay:
  # frame quantisation, robot lag and the 3.3 mm stop), while one jog lands within
  # 0.017 mm of its 0.5 mm. `continuous` keeps the paper's behaviour.
  mode: jog
  # Continuous mode. Paper: 0.1 m/s. Overshoot after a 0.25 s reaction delay at
  # 1.5 m/s²: 0.1 m/s 30.0 mm, 0.05 m/s 14.0 mm, 0.02 m/s 5.6 mm (any planned distance).
  speed_m_s: 0.1
  # Turn rate: overshoot after a 0.25 s reaction at 200 deg/s²: 20 deg/s 6.3°,
  # 10 deg/s 3.0°, 5 deg/s 1.4° (1.2 mm off at 50 mm depth). 5 deg/s; while the needle
  # turns (pitch/yaw) the tip strays at most 0.075 mm, and ends within 0.012 mm.
  rotation_rate_deg_s: 5.0
  # Ramps, up and down. 1.5 m/s² is what the tip reaches over the workspace (see coarse);
  # at 0.5 m/s² the 0.25 s-delay overshoot grows from 30.0 to 38.3 mm. 200 deg/s² (the
  # robot clamps at 458): at 10 deg/s, 100 deg/s² overshoots 3.17° against 3.00°.
  accel_m_s2: 1.5
  angular_accel_deg_s2: 200.0
  # Jog mode: one step per engagement, whatever its length, as a triangle over
  # jog_duration_s. Achieved over 20 jogs each (held 3-42 frames, all phases of the 50 Hz
  # control tick against the 60 Hz frames), mean / sd / worst error:
  #   duration  z+ [mm]                x+ [mm]                pitch+ [deg]
  #   0.10 s    0.515 / 0.056 / 0.115  0.516 / 0.041 / 0.072  0.520 / 0.042 / 0.070
  #   0.15 s    0.503 / 0.023 / 0.049  0.504 / 0.017 / 0.038  0.505 / 0.019 / 0.027
  #   0.20 s    0.500 / 0.010 / 0.017  0.500 / 0.008 / 0.017  0.500 / 0.003 / 0.010
  #   0.30 s    0.502 / 0.006 / 0.012  0.502 / 0.006 / 0.011  0.502 / 0.005 / 0.011
  #   0.20 s, trapezoid (ramps 0.25): 0.506 / 0.016 / 0.035 (z+)
  # 0.2 s: the 50 Hz tick resampling the 60 Hz frames repeats every 0.1 s, which a
  # 0.2 s triangle averages out; longer only slows the jog. Peak 5 mm/s, 0.05 m/s².
  jog_step_mm: 0.5
  jog_step_deg: 0.5
  jog_duration_s: 0.2
  jog_ramp_fraction: 0.5
  axes:
    x+:     {translate: [1, 0, 0]}
    x-:     {translate: [-1, 0, 0]}
    y+:     {translate: [0, 1, 0]}
    y-:     {translate: [0, -1, 0]}
    z+:     {translate: [0, 0, 1]}
    z-:     {translate: [0, 0, -1]}
    pitch+: {rotate: [1, 0, 0]}
    pitch-: {rotate: [-1, 0, 0]}
    yaw+:   {rotate: [0, 1, 0]}
    yaw-:   {rotate: [0, -1, 0]}
    roll+:  {rotate: [0, 0, 1]}
    roll-:  {rotate: [0, 0, -1]}

# Two-stage operation (paper 2.5), when hands and marker are both attached: one input owns
# the motion at a time. auto: the marker within near_mm of the active target, the gestures
# beyond far_mm (in between, whoever owns it keeps it). The gesture stage ends within
# 1.2-4.5 mm of its target (the simulated operator stops correcting an axis within 2 mm),
# so 5 mm hands over when the gestures are done, and one jog (0.5 mm) can never take the
# tip back out of the marker's range. A hand-over waits for the outgoing command to be
# released and the needle to rest; the viewer's switch (gesture / marker) overrides.
handover:
  mode: auto
  near_mm: 5
  far_mm: 10

# The ring-transfer task (self-adaptive motion scaling paper, Fig. 4), laid out over the
# phantom of the default plan, in the robot base frame [m].
#
# The right instrument is the Franka needle holder (its tip starts at home, O_r); the
# left one is a kinematic instrument starting at O_l. Six critical areas (the pegs A-F,
# the paper's q = 6) are where the instruments meet the "tissue": the adaptive ratio
# shrinks near them. Pegs lie 10-14 cm apart, so one trial moves the slave tips about
# 1 m in all, as in the paper's study (slave path ~0.93 m at ratio 0.2).
#
# steps: in order; each moves one arm to a place (a peg or the hand-over point H) and
# ends with a grasp or a release there. `surgemes` label the phases of the step (paper
# Table I): move (S3 right / S6 left), locate (S4 / S7), then the action (S2 / S5 grasp,
# S1 the bimanual transfer).
name: ring-transfer
start:
  right: [0.307, 0.0, 0.39]
  left: [0.36, 0.24, 0.36]
critical_areas:
  A: [0.42, -0.14, 0.24]
  B: [0.56, -0.10, 0.23]
  C: [0.46, -0.03, 0.24]
  D: [0.46, 0.08, 0.24]
  E: [0.58, 0.12, 0.23]
  F: [0.44, 0.16, 0.25]
handover: [0.50, 0.025, 0.27]
# Within this of a critical area's centre an instrument is "at" it (the ring is on the
# peg) [m].
tolerance_m: 0.002
steps:
  - {arm: right, to: A, action: grasp}
  - {arm: right, to: B, action: release}
  - {arm: right, to: B, action: grasp}
  - {arm: right, to: C, action: release}
  - {arm: right, to: C, action: grasp}
  - {arm: right, to: handover, action: hold}
  - {arm: left, to: handover, action: transfer}
  - {arm: left, to: D, action: release}
  - {arm: left, to: D, action: grasp}
  - {arm: left, to: E, action: release}
  - {arm: left, to: E, action: grasp}
  - {arm: left, to: F, action: release}

# The shipped gesture table (paper 2.3.2 and Fig. 6).
#
# Hand states follow the paper's S = (s0, s1, s2, s3, d): `fingers` lists s for index,
# middle, ring and pinky (1 = extended; the thumb is not used) and `palm` is where the palm
# faces in the Leap device frame: down, up, left (-x), right (+x), toward (+z, the
# operator), away (-z). `inward`/`outward` are hand-relative: for the right hand inward is
# left (-x).

# A finger is extended when its tip-to-wrist distance is at least this fraction of its own
# skeletal length (wrist -> metacarpal base -> four bones). Straight ~0.95, fist ~0.45.
extended_ratio: 0.72
# Cosine similarity of the palm normal with the best axis below which it faces "none".
min_palm_similarity: 0.75
# Hands tracked with lower confidence count as not tracked.
min_confidence: 0.2

# The enabling hand: present, a fist, palm down. Without it no command builds up.
enabling: {hand: left, palm: down, fingers: [0, 0, 0, 0]}

commands:
  forward:  {hand: right, palm: down,   fingers: [1, 0, 0, 0]}
  backward: {hand: right, palm: down,   fingers: [1, 1, 0, 0]}
  up:       {hand: right, palm: down,   fingers: [1, 1, 1, 1]}
  left:     {hand: right, palm: inward, fingers: [1, 0, 0, 0]}
  right:    {hand: right, palm: inward, fingers: [1, 1, 0, 0]}
  down:     {hand: right, palm: inward, fingers: [1, 1, 1, 1]}

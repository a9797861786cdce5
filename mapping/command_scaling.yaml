# Adaptive speed of the contactless commands (mapping/command_scaling.py): the factors of
# the self-adaptive ratio R(t) (mapping/scaling.py, every factor's parameters in
# mapping/scaling.yaml) scale the speed of the gestures and the marker's commands:
#   m(t) = rate_limited(clip(R(t) / reference_ratio, minimum, maximum))
# so the needle slows down near the critical areas (the plan's targets) and regains its
# speed far from them (at most the configured speed: a maximum above 1 is refused; measured
# at 1.2, going faster bought nothing and lengthened the stops).

# The switch: off keeps the configured speeds (the shipped recordings were made so);
# adaptive scales them. The session option / CLI --command-scaling overrides it, and a
# recording made with it on says so in its header. Off by default, by measurement
# (contactless bench commands --trials 5, 20 pairs per kind): gestures alone take 9 %
# longer with 11 % more commands for a tip error of 2.0 -> 1.7 mm (n.s.); in two stages
# the time is the same but the marker needs 67 % more commands and ends at 0.45 mm
# instead of 0.24 mm (n.s.).
mode: "off"  # quoted: YAML reads a bare off as false

# R_ref: the R(t) at which a command keeps its configured speed. Measured on the
# simulated gesture operator's sessions (no operator history: beta_b = R_d = -0.2;
# gamma_m 0.9 for gestures): far from the targets R is 0.26 at first (beta_r 0.5) and
# then follows beta_r, which the stop-and-go gesture paths score 0.4-0.93 segment by
# segment (R 0.17-0.6); within the "near" range (below) it falls to 0.10-0.15. 0.3 puts
# a graceful operator far away at the upper bound and a needle near a target at the
# lower one.
reference_ratio: 0.3

# Bounds of m per input, and the distance scale of OD and theta (the distance is divided
# by it before it meets scaling.yaml's fuzzy sets, drawn for master tools whose tips move
# at 20-30 mm/s: small OD below 8 mm, delta_d 10 mm).
# Gestures: at least 0.3 (0.15 m/s, ramp-up 0.45 m/s^2: a 3 mm tap then takes 80 ms
# instead of 45, so the operator's 8 ms timing jitter moves the needle a third as far),
# at most 1.0: never faster than the paper's 0.5 m/s, so a stop after a release never
# takes more than its 83 mm (README). Distance scale 5: gestures move 20 times as fast
# as a master tool, so "near" starts about 40 mm from a target.
# Measured with scaling.yaml's earlier FBN tables (bench commands --kind hands --trials 5,
# 20 pairs, seed 0; the change against off): maximum 1.2 (0.6 m/s, 120 mm stops): time
# +22 %, path +8.6 %,
# joints up to 0.77 of their limits (0.72 off); maximum 1.0: time +22 %, path +0.4 %,
# joints 0.71: going faster far away bought nothing. Distance scale 1: time +15 %,
# peak speed within 10 mm of the target +10 % (p 0.2); scale 5: +22 %, -13 % (p 0.15);
# with 2 pairs per target scale 10 cost +32 % time.
# The marker's jogs: one jog keeps its 0.5 mm / 0.5 deg and plays out at m times its
# rate, m as at its engagement, over 0.2 s / m: never faster than today's 0.2 s
# (mapping.yaml: shorter jogs land less exactly, 0.10 s: 0.515 +- 0.056 mm), at most
# twice as long (0.4 s); its range is 5-10 mm from the target anyway (the hand-over),
# the scale of the master tools.
gesture: {minimum: 0.3, maximum: 1.0, distance_scale: 5.0}
marker: {minimum: 0.5, maximum: 1.0, distance_scale: 1.0}

# xi (eq. 10, the precise degree, 0..N-1 with N = task.levels of scaling.yaml, 2): there
# is no surgeme model for gestures. The input tells what kind of motion it is: the
# gestures' coarse approach is a transport (Table I's "move to next target", xi = 0,
# gamma_m = 0.9), the marker's fine-tuning a precise operation ("locate object", xi = 1,
# gamma_m = 1.1).
precise_degree: {gesture: 0, marker: 1}

# On top of R(t)'s own smoothing (tau 0.15 s, 1.5 per s on R, i.e. 5 per s on m): at
# most 2 per second, so m also ramps where the owning input's bounds change (a
# two-stage hand-over, the viewer's switch) and never steps; 0.3 -> 1.2 takes 0.45 s. The
# mappers' velocity ramps (1.5 m/s^2) bound what the robot is asked for in any case.
rate_limit_per_s: 2.0

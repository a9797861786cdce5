# Self-adaptive motion scaling (mapping/scaling.py): every parameter of
#   R(t) = beta_b + beta_r * gamma_d - gamma_m * P(alpha)          (paper eqs. 11-12)
# Paper: Zhang et al., "A Self-Adaptive Motion Scaling Framework for Surgical Robot Remote
# Control", RA-L 2019 (shared/papers/self-adaptive-motion-scaling.txt). Values the paper
# gives are marked "paper"; the rest it estimated from its own database, which we do not
# have, so they are chosen here for our workspace (critical areas are targets on a
# phantom; the tool tip moves at up to about 100 mm/s) and say why.
#
# The paper estimated its priors and tables from its own database; ours is the simulated
# operators of `contactless bench scaling` (console/master_operator.py, 20 of them from
# novice to expert, ring transfer). The values marked "measured" below were chosen on it
# (seed 0) and checked on seed 1: transport between pegs then runs at 0.4-0.6, locating
# and grasping at a peg at 0.1-0.15, and a hand-over at 0.25-0.45, so the needle goes
# faster far away and more precisely near a peg than with the fixed 0.2.

# Situation awareness alpha: the fuzzy Bayesian network of Fig. 2 (paper II.B, eq. 1).
# Root "precise operation"; children tool-tissue interaction (evidence OD), dexterous
# operation (LV, RV) and bimanual operation (TD). Each evidence is fuzzified into
#   small(x) = 1 / (1 + exp((x - midpoint) / width)),  big(x) = 1 - small(x).
situation:
  # P(precise operation) before any evidence: no database to estimate it from, so even.
  prior_precise: 0.5
  # P(child = true | precise = true / false). Each child makes precise operation more
  # likely (the loader refuses the opposite order: P(alpha) would stop being monotone).
  # Each is about the share of the time the child is true in the ring transfer's precise
  # surgemes (S1, S2, S4, S5, S7) and in its coarse ones (S3, S6). Tool-tissue
  # interaction: most precise work is at a peg (S2/S4/S5/S7), next to none of the moving.
  # Bimanual operation: one precise surgeme in five is the hand-over (S1), and the tools
  # never meet while moving. So a hand-over counts as precise although it is far from
  # every peg (the paper's Fig. 5(c): a smaller range of the ratio in bimanual
  # operation), while tools far apart say little (likelihood ratio 0.77). Measured:
  # tool-tissue 0.95 / 0.05 with bimanual 0.7 / 0.2 left the hand-over at the upper bound
  # 0.6 (P(alpha) 0.19 there: the far pegs outvoted the near tool); 0.8 / 0.2 left
  # experts at 0.25 at the pegs. Dexterous operation is a weak sign: its evidence is fast
  # motion, which is also what a transport between targets looks like, and the ratio
  # should not brake every fast transport.
  tool_tissue: {p_true_if_precise: 0.85, p_true_if_not_precise: 0.03}
  dexterous: {p_true_if_precise: 0.6, p_true_if_not_precise: 0.4}
  bimanual: {p_true_if_precise: 0.25, p_true_if_not_precise: 0.01}
  # OD [mm], tool to the nearest critical area. small below ~8 mm, the scale of the
  # paper's delta_d = 10 mm (task.delta_d_mm); width 3 mm: "close" (small 0.73) within
  # 5 mm, "far" (small 0.02) beyond 20 mm. Measured: midpoint 10 / width 4 kept the ratio
  # low for the first 2 cm after each peg (44 % fewer clutches instead of 51 %); 5 / 2
  # let it rise before the grasp was done.
  # P(small | tool-tissue true / false): interaction happens close to a target; without
  # it the tools spend ~5 % of the time that close (passing pegs).
  object_distance_mm: {midpoint: 8.0, width: 3.0, p_small_if_true: 0.9, p_small_if_false: 0.05}
  # LV [mm/s]. The paper's slave tips averaged 14.5-22.9 mm/s over its trials (IV.C); ours
  # average 19-30 mm/s and transport at up to ~120 mm/s: big above ~60 mm/s (small 0.88 at
  # 30, 0.12 at 90). A midpoint of 20 made every transport "dexterous" and braked it.
  # Dexterous operation is the one with big motion, so P(small | true) < P(small | false).
  linear_speed_mm_s: {midpoint: 60.0, width: 15.0, p_small_if_true: 0.3, p_small_if_false: 0.8}
  # RV [deg/s]: a wrist turn of a needle or a ring is ~30 deg/s; big above that.
  rotational_speed_deg_s: {midpoint: 30.0, width: 10.0, p_small_if_true: 0.3, p_small_if_false: 0.8}
  # TD [mm], between the two tool tips (inf with one tool: big). A hand-over brings the
  # tips within ~2 cm: small below 30 mm (0.92 at 10 mm, 0.08 at 50 mm). The tools come
  # that close only to hand over (P(small | false) 0.02).
  tool_distance_mm: {midpoint: 30.0, width: 8.0, p_small_if_true: 0.95, p_small_if_false: 0.02}

# Baseline skill beta_b (paper II.C.1, eq. 3), from the operator's previous trials (an
# OperatorHistory JSON file per operator):
#   beta_b = R_d + (R_u - R_d) * min(v / max v, (n_c + n_f) / max(n_c + n_f))
baseline:
  # R_d, R_u. The other terms of eq. 11 span beta_r * gamma_d in 0.2-1.05 against
  # gamma_m * P(alpha) in 0.13-0.91, i.e. about -0.7 to +0.9 by themselves, three times
  # the paper's observed 0.1-0.6 (IV.A); a smooth operator's surgemes span 0.29-0.82 (see
  # the top). beta_b = R_d = -0.2 maps those onto 0.09-0.62, the paper's range; a better
  # record (up to R_u = +0.2) lifts the precise surgemes off the lower bound, a jerky
  # segment (beta_r 0.5) lowers everything by 0.4. R_d is also beta_b of an operator
  # without history: the most careful level. Measured: R_u = 0.2 left the best operators
  # below 0.5 in transport (49 % fewer clutches); 0.35 lets them reach the bound (0.3:
  # 50.6 % fewer clutches on seed 0, 50.1 % on seed 1; 0.35: 51.9 % and 50.6 %).
  r_lower: -0.2
  r_upper: 0.35
  # The database maxima of eq. 3, used unless computed from the stored histories
  # (database_maxima). The paper's operators averaged 14.5 / 22.9 mm/s (fixed / adaptive)
  # and 4.8 / 1.6 clutches per trial (IV.C); the maxima over single trials are taken a
  # little above those means: 30 mm/s and 8 clutches plus failures.
  max_mean_speed_m_s: 0.03
  max_clutches_plus_failures: 8

# Real-time skill beta_r (paper II.C.2, eqs. 4-8), updated at the end of each segment:
#   beta_r = max(1 / (1 + exp(S - eps1)), 1 / (1 + exp(G - eps2)))
real_time:
  # sigma (paper: 1 s), and the rate the tool tip is resampled to (the dVRK's 100 Hz).
  segment_s: 1.0
  sample_rate_hz: 100.0
  # Zero-phase Butterworth low-pass before differentiating (paper: the log dimensionless
  # jerk is sensitive to noise). Voluntary hand motion lies below ~5 Hz; 6 Hz, order 2
  # (4 after the zero-phase pass) keeps it and takes 90 % of the power out at 10 Hz
  # (physiological tremor, encoder noise differentiated three times).
  filter_cutoff_hz: 6.0
  filter_order: 2
  # 0.1 s of motion filtered on each side of the segment and then dropped, so the
  # filter's edges do not reach G and S (on a circle they raised S from 1.59 to 2.42);
  # beta_r lags by 0.1 s, a tenth of its update period.
  filter_margin_s: 0.1
  # Samples slower than 2 mm/s are left out of the curvature median (a standing tip's
  # curvature is noise); a segment that never reaches it keeps the previous beta_r.
  still_speed_m_s: 0.002
  # kappa floor before its log: radius 100 m counts as straight (G >= -2).
  curvature_floor_per_m: 0.01
  # eps1 (S, log10 dimensionless jerk) and eps2 (G, log10 curvature [1/m]); the paper
  # tunes them per application. A minimum-jerk reach has S = log10 204.8 = 2.31 (2.22
  # once filtered); eps1 = 3 scores a segment 5 times as jerky 0.5. eps2 = 1: a median
  # radius of curvature of 100 mm scores 0.5. Measured: a minimum-jerk reach gives
  # beta_r 0.95 (G -2, S 2.22), a constant-speed circle of 20 mm 0.80 (S 1.6), an arc
  # with a 1 mm 3-5 Hz wobble and 0.1 mm noise 0.21 (G 2.3, S 4.8). Measured on the
  # simulated operators' slave paths (stop-and-go, corrections, tremor): median S 3.1
  # (expert) to 4.5 (novice), median G 1.1 to 2.9; eps1 = 4 and eps2 = 2.5 put them at
  # beta_r 0.8 to 0.4 (eps1 = 3, eps2 = 1 gave 0.47 to 0.2: everyone "unskilled").
  # eps1 = 4.5 rather than 4: the slow corrections of the last millimetres before a peg
  # are jerky by this measure, and that segment's low beta_r held the first second of
  # the next transport down (8 operators, seed 0: 46 % fewer clutches with 4, 49 % with 4.5).
  epsilon_smoothness: 4.5
  epsilon_gracefulness: 2.5
  # beta_r before the first segment: no evidence either way.
  initial: 0.5

# Task awareness (paper II.D, eqs. 9-10; values paper III.B).
task:
  # gamma_d = (1 - gamma_do) + gamma_do * 2 / (1 + exp(delta_d - theta)), theta [mm] the
  # distance to the nearest critical area.
  gamma_do: 0.1
  delta_d_mm: 10.0
  # gamma_m = (1 - gamma_mo) + gamma_mo * 2 xi / (N - 1), xi the current surgeme's
  # precise degree; N = levels (paper: 2).
  gamma_mo: 0.1
  levels: 2
  # Table I: the ring-transfer surgemes and their precise degree xi with N = 2, 3, 4
  # levels (keys n2, n3, n4; higher is more precise).
  surgemes:
    S1: {description: Transfer Object Operation, n2: 1, n3: 1, n4: 2}
    S2: {description: Grasp Object with Right Hand, n2: 1, n3: 2, n4: 3}
    S3: {description: Move to Next Target with Right Hand, n2: 0, n3: 0, n4: 0}
    S4: {description: Locate Object with Right Hand, n2: 1, n3: 1, n4: 1}
    S5: {description: Grasp Object with Left Hand, n2: 1, n3: 2, n4: 3}
    S6: {description: Move to Next Target with Left Hand, n2: 0, n3: 0, n4: 0}
    S7: {description: Locate Object with Left Hand, n2: 1, n3: 1, n4: 1}

# R(t): eq. 11 bounded, then smoothed so that it never steps.
ratio:
  # The range the paper observed (IV.A, Fig. 5).
  minimum: 0.1
  maximum: 0.6
  # R before the first update: the dVRK's fixed 0.2, so switching from the fixed ratio to
  # the adaptive one does not step.
  initial: 0.2
  # First-order low-pass (tau) toward the bounded eq. 11, then a rate limit. tau 0.15 s
  # takes out the frame-to-frame noise of LV and RV (differentiated positions); at most
  # 1.5 per second (0.015 a 100 Hz sample): the full range in 0.33 s, and at a brisk
  # 100 mm/s of the master a change of the slave's speed of at most 150 mm/s², below the
  # hand's own accelerations. Measured: 0.5 per second took the whole of a 1 s transport
  # to rise from the peg's 0.1 (30 % fewer clutches instead of 51 %).
  time_constant_s: 0.15
  rate_limit_per_s: 1.5
  # R(t) is the situation of the tool being operated (the one whose path the real-time
  # skill follows); the other tool, held still meanwhile at a peg or at the hand-over,
  # moves at most at this ratio, so the resting hand's tremor and drift move it least
  # (beyond the paper, which does not say; set it to `maximum` for one ratio for both).
  # Measured (bench scaling, 20 operators, seed 0): with one ratio for both the idle
  # Franka, waiting at the hand-over through the left arm's three transports at 0.6,
  # picked up 40-50 % more path from the tremor than with the fixed 0.2, which made the
  # whole slave path 4.6 % longer than fixed (the active arms' paths were within 1 %);
  # held at 0.1 it is 1.8 % shorter (seeds 0 and 1).
  idle_tool: 0.1

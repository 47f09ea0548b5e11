# Every numbered table and figure, and the quantitative and qualitative claims, of Sections V-VII
# of Tu & Lee (2004), as checks that `mlflc reproduce` measures over ensembles of perturbed
# starts. Each claim: where it is (with a short quote), what the paper prints, the checks (each
# evaluated per member of an ensemble, holding for a `fraction` of them), and the verdict we
# expect today with its reason. `mlflc reproduce` exits 5 when a verdict differs from the one
# expected here: a regression, or an improvement, both worth a look. A check whose 95 % interval
# contains its `fraction` is undecided, and its claim then allows the verdicts it could give
# either way.
#
# Check kinds:
#   design:      {poles: [...], coefficients: [...], atol: A}  or  {poles, scaling_times_62_8: 3x6, atol}
#   walks:       {experiment: E}                                  the member walked the whole duration
#   bound:       {experiment: E, metric: M[i], min: a, max: b}
#   compare:     {experiment: E, metric: M[i], op: "<" | ">", than: F, factor: k}   E's M op k * F's M, per member
#   value:       {experiment: E, metric: M[i], value: v, rtol: r}  within r of a printed value
#   steps:       {experiment: E, field: duration|length|hip_height, stat: mean|min|max|spread|trend,
#                 window: [t0, t1], min: a, max: b}   a statistic of the touchdown rows (trend: per step)
#   step_count:  {experiment: E, window: [t0, t1], duration_below: d, count: [lo, hi]}
#   stability:   {experiment: E}                      the gait's Poincaré map: both estimates of max |λ| below 1
#   fsc_switching_line: {}                            Lemma 1: the FSC output vanishes on E_e + E_c = 0
# A `fraction` (default 1) is the share of members a check must hold for.

members: 16
stability_members: 1200

experiments:
  fig09: {config: fig09_small_error.yaml}
  fig07: {config: fig07_large_error.yaml}
  fig11: {config: fig11_impact_3kg.yaml}
  fig13: {config: fig13_varying_speed.yaml}
  fig13_paper_rules:
    config: fig13_varying_speed.yaml
    set: {gait.switching: step_start, gait.transition: jump}
  table2_pole_0.2: {config: table2_pole_0.2.yaml}
  table2_pole_1.0: {config: table2_pole_1.0.yaml}
  printed_actuation:
    config: fig09_small_error.yaml
    set: {controller.actuation: paper, simulation.duration: 1.0}

claims:
  # ----------------------------------------------------------------- Section V-VI.1: the design
  - id: eq29-coefficients
    where: Section VI.1, Eq. (29)
    quote: "Let the five poles be -0.2, -5+5i, -5-5i, 4.8+5i, and 4.8-5i. Then, the characteristic function is ..."
    paper: "1, 0.6, 2.1, 0.8, 2402.1, 480.4"
    checks:
      - design: {poles: [-0.2, "-5+5j", "-5-5j", "4.8+5j", "4.8-5j"], coefficients: [1, 0.6, 2.1, 0.8, 2402.1, 480.4], atol: 0.05}
    expected: holds
    reason: The printed coefficients are those of the listed poles, rounded to one decimal (E4).

  - id: eq30-scaling-factors
    where: Section VI.1, the G lists after Eq. (30)
    quote: "the larger coefficients 480.4/62.8 and 2402.1/62.8 respectively are assigned to G_1,1 and G_1,2"
    paper: "S1 = [480.4, 2402.1, 0.8, 2.1, 0.6, 1.0]/62.8; S2, S3 rotated"
    checks:
      - design:
          poles: [-0.2, "-5+5j", "-5-5j", "4.8+5j", "4.8-5j"]
          scaling_times_62_8: [[480.4, 2402.1, 0.8, 2.1, 0.6, 1.0], [0.6, 1.0, 480.4, 2402.1, 0.8, 2.1], [0.8, 2.1, 0.6, 1.0, 480.4, 2402.1]]
          atol: 0.05
    expected: holds
    reason: With the typos of the G lists read as E4 says (G_1,5 x3, G_1,6 and G_2,6 misnamed G_2,3).

  - id: eq31-coefficients
    where: Section VI.1, Eq. (31)
    quote: "When the five poles are changed into -1, -5+5i, -5-5i, 4.8+5i, and 4.8-5i, Eq. (30) becomes ..."
    paper: "1, 1.6, 2.5, 2.8, 2402.5, 2882.4"
    checks:
      - design: {poles: [-1.0, "-5+5j", "-5-5j", "4.8+5j", "4.8-5j"], coefficients: [1, 1.6, 2.5, 2.8, 2402.5, 2882.4], atol: 0.05}
    expected: does not
    reason: The printed coefficients belong to a first pole of -1.2, not the -1.0 the text and Table 2 state (E4); with -1.0 they are 1, 1.4, 2.44, 2.44, 2402.4, 2402.0.

  - id: fig07-design
    where: Section VI.2, the characteristic function of the Fig. 7 design
    quote: "When the five poles are chosen as -0.1794, -3+5i, -3-5i, 3+5i, and 3-5i, Eq. (30) becomes ..."
    paper: "1, 0.2, 32, 5.7, 1156, 207.4; G_2,6 = 3.2/62.8"
    checks:
      - design: {poles: [-0.1794, "-3+5j", "-3-5j", "3+5j", "3-5j"], coefficients: [1, 0.2, 32, 5.7, 1156, 207.4], atol: 0.05}
      - design:
          poles: [-0.1794, "-3+5j", "-3-5j", "3+5j", "3-5j"]
          scaling_times_62_8: [[207.4, 1156, 5.7, 32, 0.2, 1], [0.2, 1, 207.4, 1156, 5.7, 3.2], [5.7, 32, 0.2, 1, 207.4, 1156]]
          atol: 0.05
    expected: partly
    reason: The polynomial is right; the printed G_2,6 = 3.2/62.8 is a misprint of 32/62.8 (E11).

  - id: fig09-design
    where: Section VI.2, the characteristic function of the Fig. 9 design
    quote: "When the five poles are changed into -0.1794, -6+5i, -6-5i, 6+5i, and 6-5i, Eq. (30) becomes ..."
    paper: "1, 0.2, -22, -3.9, 3721, 667.5"
    checks:
      - design: {poles: [-0.1794, "-6+5j", "-6-5j", "6+5j", "6-5j"], coefficients: [1, 0.2, -22, -3.9, 3721, 667.5], atol: 0.05}
    expected: holds
    reason: To the paper's rounding (0.1794 printed 0.2, -3.9468 printed -3.9).

  - id: gains-satisfy-eq20
    where: Section VI.1, after Eq. (30)
    quote: "the de-normalized scaling factors can be selected by G_1,u = 1500, G_2,u = 1000 and G_3,u = 1500 to satisfy Eq. (20)"
    paper: "G_u = 1500, 1000, 1500 satisfy Lemma 3"
    checks:
      - bound: {experiment: fig09, metric: "lemma3_holds[0]", min: 1.0}
      - bound: {experiment: fig09, metric: "lemma3_holds[1]", min: 1.0}
      - bound: {experiment: fig09, metric: "lemma3_holds[2]", min: 1.0}
    expected: partly
    reason: Along the Fig. 9 walk the condition holds for the stance surface at every control update, but not at every update for the torso and the swing surfaces; the swing surface would need a larger gain than the 1500 N·m given (E18).

  - id: lemma3-premise-printed-actuation
    where: Section IV, Eq. (19)
    quote: "the matrix C0^T G(Y) is upper and lower bounded by g_l ... g_l = lambda_min{C0^T G(Y)}"
    paper: "g_l > 0, so that a gain satisfying Eq. (20) exists"
    checks:
      - bound: {experiment: printed_actuation, metric: lemma3_g_lower_min, min: 1.0e-12}
    expected: does not
    reason: With T entering through the printed input matrix, g_l is negative at every state of the walk; no gain can satisfy the lemma (E5, E18). The decoupled actuation makes it positive.

  - id: lemma1-switching-line
    where: Section III, Lemma 1
    quote: "Then the FSC has a switching line G_1 x_1 + G_2 x_2 = 0"
    paper: "the FSC output vanishes on the switching line E_e + E_c = 0"
    checks:
      - fsc_switching_line: {}
    expected: holds
    reason: The rule table's diagonal U_0 with complement sets (E10).

  - id: poles-shape-the-response
    where: Section V
    quote: "the pole will result in a fast time response as its location is far away from the origin"
    paper: "the listed poles set the decay of the sliding motion"
    checks: []
    expected: not checkable
    reason: In the paper's designs every joint decays on the switching manifold at the real pole's rate (0.1794, 0.2 or 1.0 1/s) whatever the complex pairs, which only weight the joints (E19, mlflc design); the poles do not set the response the way the text says, and no run can test the text's statement as made.

  # ----------------------------------------------------------------- Table 2 and Fig. 6
  - id: table2-pi-order
    where: Table 2
    quote: "when pole location is changed from -0.2 to -1.0, the biped system achieves faster time response and smaller PI"
    paper: "PI 0.0024 (pole -1.0) < 0.0027 (pole -0.2)"
    checks:
      - compare: {experiment: table2_pole_1.0, metric: performance_index, op: "<", than: table2_pole_0.2, fraction: 0.75}
    expected: holds
    reason: The ordering of the paper's index reproduces over perturbed starts (E6, E9).

  - id: table2-pi-values
    where: Table 2
    quote: "PI = 0.0027 ... PI = 0.0024"
    paper: "0.0027 and 0.0024"
    checks:
      - value: {experiment: table2_pole_0.2, metric: performance_index, value: 0.0027, rtol: 0.5}
      - value: {experiment: table2_pole_1.0, metric: performance_index, value: 0.0024, rtol: 0.5}
    expected: does not
    reason: Every reading of Eq. (4) gives values some 50 times the printed ones for these one-step runs (E13, E20); the printed values cannot come out of the index as defined.

  - id: table2-rise-theta1
    where: Table 2
    quote: "Rise time of theta_1: 0.575 (pole -0.2), 0.575 (pole -1.0)"
    paper: "0.575 s for both"
    checks:
      - value: {experiment: table2_pole_0.2, metric: "rise_time[0]", value: 0.575, rtol: 0.25}
      - value: {experiment: table2_pole_1.0, metric: "rise_time[0]", value: 0.575, rtol: 0.25}
    expected: does not
    reason: 0.575 s is longer than the 0.5 s single-support run it is measured on (E7, E20).

  - id: table2-rise-faster
    where: Table 2, Remark 2
    quote: "the biped system achieves faster time response"
    paper: "rise times 0.115 and 0.13 s (pole -1.0) against 0.21 and 0.21 s (pole -0.2) for theta_2, theta_3"
    checks:
      - compare: {experiment: table2_pole_1.0, metric: "rise_time[0]", op: "<", than: table2_pole_0.2, fraction: 0.75}
      - compare: {experiment: table2_pole_1.0, metric: "rise_time[1]", op: "<", than: table2_pole_0.2, fraction: 0.75}
      - compare: {experiment: table2_pole_1.0, metric: "rise_time[2]", op: "<", than: table2_pole_0.2, fraction: 0.75}
    expected: partly
    reason: With E7's rise time the stance leg and the torso respond faster with pole -1.0, the swing leg does not.

  - id: table2-rise-values
    where: Table 2
    quote: "Rise time of theta_2 and theta_3: 0.21, 0.21 (pole -0.2); 0.115, 0.13 (pole -1.0)"
    paper: "0.21, 0.21; 0.115, 0.13 s"
    checks:
      - value: {experiment: table2_pole_0.2, metric: "rise_time[1]", value: 0.21, rtol: 0.25}
      - value: {experiment: table2_pole_0.2, metric: "rise_time[2]", value: 0.21, rtol: 0.25}
      - value: {experiment: table2_pole_1.0, metric: "rise_time[1]", value: 0.115, rtol: 0.25}
      - value: {experiment: table2_pole_1.0, metric: "rise_time[2]", value: 0.13, rtol: 0.25}
    expected: does not
    reason: The paper does not define its rise time (E7). With ours the pole -0.2 rise times come near the printed 0.21 s in many starts but not in all, and the pole -1.0 rise times are well above the printed 0.115 and 0.13 s in almost every start.

  - id: fig06-response
    where: Fig. 6
    quote: "The comparison of the time responses among the different switching surfaces"
    paper: "the pole -1.0 design tracks better over the step than the pole -0.2 design"
    checks:
      - compare: {experiment: table2_pole_1.0, metric: "rms_error_deg[0]", op: "<", than: table2_pole_0.2, fraction: 0.75}
      - compare: {experiment: table2_pole_1.0, metric: absolute_index, op: "<", than: table2_pole_0.2, fraction: 0.75}
    expected: holds
    reason: With the 1 ms zero-order hold (E9).

  # ----------------------------------------------------------------- Figs. 7-10
  - id: fig07-large-error
    where: Section VI.2, Fig. 7
    quote: "Figure 7 shows the simulation result for every joint to track its desired trajectory with large error."
    paper: "large tracking error"
    checks:
      - compare: {experiment: fig07, metric: "rms_error_deg[0]", op: ">", than: fig09, factor: 3.0}
      - compare: {experiment: fig07, metric: absolute_index, op: ">", than: fig09, factor: 2.0}
    expected: holds
    reason: Fig. 7's surfaces are about 3.2 times smaller than Fig. 9's (E19).

  - id: fig07-touches-down-early
    where: Section VI.2, about Figs. 7-8
    quote: "the biped cannot perform every single-support phase completely because the swing leg touches on the ground too early"
    paper: "steps shorter than T_m = 0.5 s"
    checks:
      - steps: {experiment: fig07, field: duration, stat: mean, max: 0.49}
    expected: does not
    reason: With the Fig. 7 design the steps come out longer than T_m = 0.5 s, not shorter (E20).

  - id: fig08-height-descending
    where: Fig. 8
    quote: "The height of the biped robot is descending gradually"
    paper: "the hip height drops from step to step"
    checks:
      - steps: {experiment: fig07, field: hip_height, stat: trend, max: -0.002}
    expected: does not
    reason: The hip height at touchdown does not drop from step to step with the Fig. 7 design here; it varies with the late and irregular steps.

  - id: fig09-small-error
    where: Section VI.2, Fig. 9
    quote: "The joint trajectories ... the case of a small tracking error"
    paper: "small tracking error"
    checks:
      - bound: {experiment: fig09, metric: rms_error_deg, max: 2.0}
    expected: holds
    reason: Every joint tracks within 2 degrees RMS in every start.

  - id: fig09-walks
    where: Section VI.2, Figs. 9-10
    quote: "The biped robot is under control and performs walks perfectly."
    paper: "walks"
    checks:
      - walks: {experiment: fig09}
      - steps: {experiment: fig09, field: duration, stat: mean, min: 0.47, max: 0.53}
    expected: holds
    reason: Every member walks 10 s in steps of T_m = 0.5 s.

  - id: fig10-same-height
    where: Fig. 10
    quote: "the biped robot controlled to maintain the same height between walking cycles"
    paper: "the same hip height at every touchdown"
    checks:
      - steps: {experiment: fig09, field: hip_height, stat: spread, max: 0.02}
    expected: holds
    reason: The hip height at every touchdown stays within 2 cm.

  - id: fig07-fig10-better-design
    where: Section VI.2, after Fig. 10
    quote: "Figs. 7-10 show that the pole locations can be designed to vary the normalized scaling factors to achieve better biped walking performance."
    paper: "the Fig. 9 design walks better than the Fig. 7 design"
    checks:
      - compare: {experiment: fig09, metric: absolute_index, op: "<", than: fig07}
      - compare: {experiment: fig09, metric: performance_index, op: "<", than: fig07, fraction: 0.75}
    expected: partly
    reason: The absolute index ranks Fig. 9 far ahead in every start; the paper's own index, scale-free, does not tell the two apart (E13).

  - id: fig09-gait-stable
    where: Section VII; the Fig. 9 walk
    quote: "the MLFLC provides for stable control"
    paper: "a stable walk"
    checks:
      - stability: {experiment: fig09}
    expected: holds
    reason: The Fig. 9 gait's Poincaré map has its multipliers well inside the unit circle by both estimates (E22).

  # ----------------------------------------------------------------- Figs. 11-12
  - id: fig11-tolerates-3kg
    where: Section VI.2, Figs. 11-12
    quote: "the biped walking can tolerate a reactive force of 3 kg due to its sole touching the ground"
    paper: "walks with the 3 kg impact"
    checks:
      - walks: {experiment: fig11}
      - bound: {experiment: fig11, metric: "rms_error_deg[0]", max: 2.0}
    expected: holds
    reason: With the impact read as E15 says (3 kg g upwards on the trailing foot for 0.1 s after each touchdown).

  # ----------------------------------------------------------------- Figs. 13-14, varying speed
  - id: fig13-walks
    where: Section VI.2, Figs. 13-14
    quote: "Fig. 13 and Fig. 14 show that the MLFLC can control the biped walking system at varying speeds."
    paper: "walks through the speed changes"
    checks:
      - walks: {experiment: fig13}
    expected: holds
    reason: With the transition step and the nearest-touchdown rule of E17 every member walks.

  - id: fig13-gait-periods
    where: Section VI.2, Fig. 13
    quote: "The gait speed of the biped walking is theta_m = 35 deg and T_m = 1.0, but is changed theta_m = 15 deg and T_m = 0.5 during the time between 4 and 6 seconds."
    paper: "1.0 s steps before 4 s and after 6 s"
    checks:
      - steps: {experiment: fig13, field: duration, stat: mean, window: [0.0, 4.0], min: 0.95, max: 1.05}
      - steps: {experiment: fig13, field: duration, stat: mean, window: [7.0, 10.0], min: 0.95, max: 1.05}
    expected: holds
    reason: Outside the window of the change the steps keep the schedule's T_m = 1.0 s.

  - id: fig13-short-steps-in-window
    where: Section VI.2, Fig. 13
    quote: "changed theta_m = 15 deg and T_m = 0.5 during the time between 4 and 6 seconds"
    paper: "short 0.5 s steps between 4 and 6 s"
    checks:
      - step_count: {experiment: fig13, window: [4.0, 6.3], duration_below: 0.75, count: [3, 5]}
      - step_count: {experiment: fig13_paper_rules, window: [4.0, 6.3], duration_below: 0.75, count: [3, 5]}
    expected: partly
    reason: When a change takes effect at the touchdown nearest its time (E17), the short steps fill the window from 4 to 6 s; when it waits for the first step that starts after it (the reading nearest the paper's text), the window holds too few of them.

  - id: conclusion-stable-during-change
    where: Section VII
    quote: "When a biped robot needs to change its walking speed, the MLFLC provides for stable control during change."
    paper: "no loss of control at the speed changes"
    checks:
      - bound: {experiment: fig13, metric: "max_error_deg[0]", max: 8.0}
      - bound: {experiment: fig13_paper_rules, metric: "max_error_deg[0]", max: 8.0}
    expected: partly
    reason: With E17's transition step the stance leg stays within a few degrees of its reference through both changes; with the paper's jump to the new gait the reference itself jumps, and the error reaches tens of degrees at each change.

  - id: conclusion-denormalized-stability
    where: Section VII
    quote: "the de-normalized scaling factors of the MLFLC can be designed for ensuring the system stability"
    paper: "G_u chosen by Lemma 3 ensure stability"
    checks:
      - bound: {experiment: fig09, metric: "lemma3_min_margin[2]", min: 0.0}
    expected: does not
    reason: The paper's gains do not satisfy Lemma 3 for the swing surface along the walk (E18); the walk is stable all the same, so the condition is not what ensures it.

  - id: conclusion-simplifies-design
    where: Section VII
    quote: "the MLFLC simplifies the MIMO FLC design for better performance"
    paper: "a simpler design procedure"
    checks: []
    expected: not checkable
    reason: A statement about design effort, not about any run.

  - id: problem3-varying-period
    where: Section II, Problem 3
    quote: "An MLFLC is designed to control the biped system for following the desired walking pattern in (5)-(7), even if T_m in (5)-(7) is varying."
    paper: "tracking at every T_m of the schedule"
    checks:
      - bound: {experiment: fig13, metric: "rms_error_deg[0]", max: 2.0}
    expected: holds
    reason: The stance leg tracks within 2 degrees RMS through both speeds.

  - id: printed-actuation-falls
    where: Section III, Eq. (16) with Appendix A's N
    quote: "T_l = -G_l,u (C_l^T x + sgn(C_l^T x) delta_l)"
    paper: "the controller as printed, T through N"
    checks:
      - walks: {experiment: printed_actuation}
    expected: does not
    reason: Applied through the printed input matrix, the swing leg is pushed along its own error and the biped falls at once (E5).

# The report's figures: `mlflc plot` kinds drawn from member 0 of an experiment (the start as
# written), beside the caption of the paper's figure they stand for.
figures:
  - {id: fig03-fsc, kind: fsc, experiments: [fig09], paper: Fig. 3,
     caption: "The Fuzzy Suction Controller (FSC) linguistic rules"}
  - {id: fig06-compare, kind: compare, experiments: [table2_pole_0.2, table2_pole_1.0], paper: Fig. 6,
     caption: "The comparison of the time responses among the different switching surfaces"}
  - {id: fig07-trajectories, kind: trajectories, experiments: [fig07], paper: Fig. 7,
     caption: "The joint trajectories of the biped robot controlled for tracking the desired trajectories: the case of a large tracking error (the dotted line is desired and the solid line is actual)"}
  - {id: fig08-steps, kind: steps, experiments: [fig07], paper: Fig. 8,
     caption: "The height of the biped robot is descending gradually"}
  - {id: fig09-trajectories, kind: trajectories, experiments: [fig09], paper: Fig. 9,
     caption: "The joint trajectories of the biped robot controlled for tracking the desired trajectories: the case of a small tracking error (the dotted line is desired and solid line is actual)"}
  - {id: fig10-stick, kind: stick, experiments: [fig09], paper: Fig. 10,
     caption: "The stick diagram: the biped robot controlled to maintain the same height between walking cycles"}
  - {id: fig11-trajectories, kind: trajectories, experiments: [fig11], paper: Fig. 11,
     caption: "The joint trajectories of the biped robot bearing the impact effect of 3 kg"}
  - {id: fig12-stick, kind: stick, experiments: [fig11], paper: Fig. 12,
     caption: "The stick diagram as the biped walking bears 3kg impact effect"}
  - {id: fig13-trajectories, kind: trajectories, experiments: [fig13], paper: Fig. 13,
     caption: "The joint trajectories of the biped controlled for varying the walking speed (the dot line is desired and solid line is actual)"}
  - {id: fig13-steps, kind: steps, experiments: [fig13], paper: Fig. 13,
     caption: "The joint trajectories of the biped controlled for varying the walking speed: here the steps, against the schedule"}
  - {id: fig14-stick, kind: stick, experiments: [fig13], paper: Fig. 14,
     caption: "The stick diagram of the biped walking during speed variation"}

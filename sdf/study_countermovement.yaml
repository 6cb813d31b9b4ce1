# drake_jump study: squat jump versus countermovement jump over dSTIM/dt.
# Run it with `drake-jump study countermovement`. Format: drake_jump/studies/format.py.
name: countermovement
description: >
  Does a countermovement raise jump height because of active-state development
  (Bobbert & Casius 2005, MSSE 37:440-446)? At each dSTIM/dt (instant, 10, 5 and
  2.5 /s; used for the drop after a switch-off and for the rise after a switch-on) the
  countermovement jump (CMJ) from upright standing is optimised over the switch-off
  times of GAS and GLU (SOL's is the reference; VAS, RF and HAM, unstimulated in
  standing, switch off with it) and the six switch-on times, under the family's default
  depth limit: the CM not lower than in the squat posture, and every parallel elastic
  element slack (deeper, or with the trunk folded over the hip, the model leaves the
  postures it was built for); the squat jump (SJ) starts at rest in the posture of the
  CMJ's lowest CM position (as in the paper) and its six switch times are optimised at
  the same dSTIM/dt. Both stand on toe and heel. Each CMJ is optimised with three seeds
  (the spread of their optima is in the summary), starting from the optimum that long
  searches found at its rate (README, Countermovement jumps); each SJ starts from the
  switch-on times of the CMJ at its rate.
model: revised
heel_contact: true
optimizer:
  max_evaluations: 3000
  popsize: 8
  # each CMJ starts at the optimum of a long search: a first step of 0.3 of each
  # variable's scale refines it (with the default 1.0 the first generation's best fell
  # 0.3-3.3 cm below the optimum and came back within 0.1 mm after 330-1020 jumps;
  # with 0.3, 0.5-3.2 mm below and 170-420 jumps)
  sigma0: 0.3
fast:
  max_evaluations: 16
  popsize: 8
conditions:
  - name: CMJ_inf
    description: countermovement jump, instantaneous switches
    control:
      optimise:
        family: countermovement
        drop_rate: .inf
        seeds: 3
        reference_muscle: SOL
        free_off: [GAS, GLU]
        scale_s: {GAS.off: 0.01, GLU.off: 0.01, SOL.on: 0.007, GAS.on: 0.01, VAS.on: 0.001, RF.on: 0.0005, GLU.on: 0.0005, HAM.on: 0.0015}
        initial_off_s: {SOL: 0.057900, GAS: 0.354600, VAS: 0.057900, RF: 0.057900, GLU: 0.000000, HAM: 0.057900}
        initial_on_s: {SOL: 0.624200, GAS: 0.614200, VAS: 0.631200, RF: 0.148400, GLU: 0.398700, HAM: 0.404700}
  - name: SJ_inf
    description: squat jump from the lowest posture of CMJ_inf, instantaneous switches
    start: {lowest_posture_of: CMJ_inf}
    control:
      optimise: {family: switch_time, ramp_rate: .inf, initial: CMJ_inf}
  - name: CMJ_10
    description: countermovement jump, dSTIM/dt 10/s
    control:
      optimise:
        family: countermovement
        drop_rate: 10
        seeds: 3
        reference_muscle: SOL
        free_off: [GAS, GLU]
        scale_s: {GAS.off: 0.01, GLU.off: 0.01, SOL.on: 0.007, GAS.on: 0.01, VAS.on: 0.001, RF.on: 0.0005, GLU.on: 0.0005, HAM.on: 0.0015}
        initial_off_s: {SOL: 0.028160, GAS: 0.036229, VAS: 0.028160, RF: 0.028160, GLU: 0.000000, HAM: 0.028160}
        initial_on_s: {SOL: 0.582520, GAS: 0.490954, VAS: 0.574966, RF: 0.092512, GLU: 0.364496, HAM: 0.359020}
  - name: SJ_10
    description: squat jump from the lowest posture of CMJ_10, dSTIM/dt 10/s
    start: {lowest_posture_of: CMJ_10}
    control:
      optimise: {family: switch_time, ramp_rate: 10, initial: CMJ_10}
  - name: CMJ_5
    description: countermovement jump, dSTIM/dt 5/s
    control:
      optimise:
        family: countermovement
        drop_rate: 5
        seeds: 3
        reference_muscle: SOL
        free_off: [GAS, GLU]
        scale_s: {GAS.off: 0.01, GLU.off: 0.01, SOL.on: 0.007, GAS.on: 0.01, VAS.on: 0.001, RF.on: 0.0005, GLU.on: 0.0005, HAM.on: 0.0015}
        initial_off_s: {SOL: 0.013061, GAS: 0.000000, VAS: 0.013061, RF: 0.013061, GLU: 0.015846, HAM: 0.013061}
        initial_on_s: {SOL: 0.519678, GAS: 0.449093, VAS: 0.513505, RF: 0.070645, GLU: 0.345383, HAM: 0.340458}
  - name: SJ_5
    description: squat jump from the lowest posture of CMJ_5, dSTIM/dt 5/s
    start: {lowest_posture_of: CMJ_5}
    control:
      optimise: {family: switch_time, ramp_rate: 5, initial: CMJ_5}
  - name: CMJ_2.5
    description: countermovement jump, dSTIM/dt 2.5/s
    control:
      optimise:
        family: countermovement
        drop_rate: 2.5
        seeds: 3
        reference_muscle: SOL
        free_off: [GAS, GLU]
        scale_s: {GAS.off: 0.01, GLU.off: 0.01, SOL.on: 0.007, GAS.on: 0.01, VAS.on: 0.001, RF.on: 0.0005, GLU.on: 0.0005, HAM.on: 0.0015}
        initial_off_s: {SOL: 0.000000, GAS: 0.208268, VAS: 0.000000, RF: 0.000000, GLU: 0.194217, HAM: 0.000000}
        initial_on_s: {SOL: 0.547428, GAS: 0.424520, VAS: 0.542038, RF: 0.055138, GLU: 0.374670, HAM: 0.374351}
  - name: SJ_2.5
    description: squat jump from the lowest posture of CMJ_2.5, dSTIM/dt 2.5/s
    start: {lowest_posture_of: CMJ_2.5}
    control:
      optimise: {family: switch_time, ramp_rate: 2.5, initial: CMJ_2.5}
comparisons:
  - name: countermovement_effect
    description: The countermovement jump minus the squat jump at each dSTIM/dt.
    axis: "dSTIM/dt (1/s; inf: instantaneous)"
    keys:
      - apex_height_m
      - lowest_cm_height_m
      - propulsion_work_J
      - propulsion_efficacy
      - other_kinetic_energy_at_lowest_cm_J
      - propulsion_mtc_work_J
      - active_state_at_start_of_shortening
    explain: true
    report: true
    pairs:
      - {baseline: SJ_inf, condition: CMJ_inf, label: inf, x: .inf}
      - {baseline: SJ_10, condition: CMJ_10, label: "10", x: 10}
      - {baseline: SJ_5, condition: CMJ_5, label: "5", x: 5}
      - {baseline: SJ_2.5, condition: CMJ_2.5, label: "2.5", x: 2.5}

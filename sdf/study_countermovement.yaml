# drake_jump study: squat jump versus countermovement jump over dSTIM/dt.
# Run it with `drake-jump study countermovement`. Format: drake_jump/studies/format.py.
name: countermovement
description: >
  Does a countermovement raise jump height because of active-state development
  (Bobbert & Casius 2005, MSSE 37:440-446)? At each dSTIM/dt (instant, 10, 5 and
  2.5 /s; used for the drop after a switch-off and for the rise after a switch-on) the
  countermovement jump (CMJ) from upright standing is optimised over the switch-off
  times of SOL and GAS (GLU's is the reference; VAS, RF and HAM, unstimulated in
  standing, switch off with it) and the six switch-on times, its CM not lower than in
  the squat posture (the family's default depth limit: deeper, the model folds beyond
  the postures it was built for); the squat jump (SJ) starts at rest in the posture of
  the CMJ's lowest CM position (as in the paper) and its six switch times are optimised
  at the same dSTIM/dt. Both stand on toe and heel. Each CMJ is optimised with three
  seeds (the spread of their optima is in the summary), starting from the optimum of
  twelve free times that the previous version of this study found at its rate with
  6000 jumps (the switch-off times of VAS, RF and HAM there do nothing and are
  ignored); each SJ starts from the switch-on times of the CMJ at its rate.
model: revised
heel_contact: true
optimizer:
  max_evaluations: 1200
  popsize: 12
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
        initial_off_s: {SOL: 0.002578, GAS: 0.036389, VAS: 0.151916, RF: 0.055280, GLU: 0.000000, HAM: 0.035081}
        initial_on_s: {SOL: 0.494957, GAS: 0.452134, VAS: 0.478201, RF: 0.132693, GLU: 0.344836, HAM: 0.391011}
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
        initial_off_s: {SOL: 0.002158, GAS: 0.006524, VAS: 0.031868, RF: 0.068782, GLU: 0.006608, HAM: 0.000000}
        initial_on_s: {SOL: 0.501797, GAS: 0.464781, VAS: 0.500099, RF: 0.086604, GLU: 0.337041, HAM: 0.352793}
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
        initial_off_s: {SOL: 0.001693, GAS: 0.000000, VAS: 0.002020, RF: 0.048192, GLU: 0.004197, HAM: 0.003369}
        initial_on_s: {SOL: 0.506388, GAS: 0.441999, VAS: 0.501438, RF: 0.059414, GLU: 0.333861, HAM: 0.328648}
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
        initial_off_s: {SOL: 0.000000, GAS: 0.205611, VAS: 0.002377, RF: 0.049375, GLU: 0.188647, HAM: 0.006717}
        initial_on_s: {SOL: 0.544035, GAS: 0.429140, VAS: 0.539861, RF: 0.054704, GLU: 0.374102, HAM: 0.371527}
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

# drake_jump study: squat jump versus countermovement jump over dSTIM/dt.
# Run it with `drake-jump study countermovement`. Format: drake_jump/studies/format.py.
name: countermovement
description: >
  Does a countermovement raise jump height because of active-state development
  (Bobbert & Casius 2005, MSSE 37:440-446)? At each dSTIM/dt (instant, 10, 5 and
  2.5 /s; used for the drop after a switch-off and for the rise after a switch-on) the
  countermovement jump (CMJ) from upright standing is optimised over its twelve switch
  times, its CM not lower than in the squat posture (the family's default depth limit:
  deeper, the model folds beyond the postures it was built for); the squat jump (SJ)
  starts at rest in the posture of the CMJ's lowest CM position (as in the paper) and
  its six switch times are optimised at the same dSTIM/dt. Both stand on toe and heel.
  Each rate's optimisations start from the previous rate's optima (the first SJ from
  the first CMJ's switch-on times).
model: revised
heel_contact: true
optimizer:
  max_evaluations: 6000
fast:
  max_evaluations: 16
  popsize: 8
conditions:
  - name: CMJ_inf
    description: countermovement jump, instantaneous switches
    control:
      optimise: {family: countermovement, drop_rate: .inf}
  - name: SJ_inf
    description: squat jump from the lowest posture of CMJ_inf, instantaneous switches
    start: {lowest_posture_of: CMJ_inf}
    control:
      optimise: {family: switch_time, ramp_rate: .inf, initial: CMJ_inf}
  - name: CMJ_10
    description: countermovement jump, dSTIM/dt 10/s
    control:
      optimise: {family: countermovement, drop_rate: 10, initial: CMJ_inf}
  - name: SJ_10
    description: squat jump from the lowest posture of CMJ_10, dSTIM/dt 10/s
    start: {lowest_posture_of: CMJ_10}
    control:
      optimise: {family: switch_time, ramp_rate: 10, initial: SJ_inf}
  - name: CMJ_5
    description: countermovement jump, dSTIM/dt 5/s
    control:
      optimise: {family: countermovement, drop_rate: 5, initial: CMJ_10}
  - name: SJ_5
    description: squat jump from the lowest posture of CMJ_5, dSTIM/dt 5/s
    start: {lowest_posture_of: CMJ_5}
    control:
      optimise: {family: switch_time, ramp_rate: 5, initial: SJ_10}
  - name: CMJ_2.5
    description: countermovement jump, dSTIM/dt 2.5/s
    control:
      optimise: {family: countermovement, drop_rate: 2.5, initial: CMJ_5}
  - name: SJ_2.5
    description: squat jump from the lowest posture of CMJ_2.5, dSTIM/dt 2.5/s
    start: {lowest_posture_of: CMJ_2.5}
    control:
      optimise: {family: switch_time, ramp_rate: 2.5, initial: SJ_5}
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

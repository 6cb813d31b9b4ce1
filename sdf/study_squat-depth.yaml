# drake_jump study: a sweep of initial squat depth.
# Run it with `drake-jump study squat-depth`. Format: drake_jump/studies/format.py.
name: squat-depth
description: >
  Start postures from shallow to deep: the flexion of ankle, knee and hip of the squat
  posture times 0.7, 0.8, 0.9, 1 and 1.1 (drake_jump.model.manipulations.squat_depth_posture),
  each turned about the toe so that the CM is above it; each condition starts from its
  own static equilibrium and is optimised.
model: revised
conditions:
  - name: depth_0.7
    manipulations: ["posture:depth=0.7"]
    control: optimise
  - name: depth_0.8
    manipulations: ["posture:depth=0.8"]
    control: optimise
  - name: depth_0.9
    manipulations: ["posture:depth=0.9"]
    control: optimise
  - name: depth_1
    description: the squat posture, re-balanced on the toe
    manipulations: ["posture:depth=1"]
    control: optimise
  - name: depth_1.1
    manipulations: ["posture:depth=1.1"]
    control: optimise
comparisons:
  - conditions: [depth_0.7, depth_0.8, depth_0.9, depth_1, depth_1.1]
    baseline: depth_1

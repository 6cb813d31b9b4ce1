# drake_jump sweep: which property matters (Bobbert & van Soest 1994, one at a time).
# Run it with `drake-jump study sensitivity`. Format: drake_jump/studies/sweep.py.
name: sensitivity
description: >
  Fmax, optimal CE length and SE strain at Fmax of each of the six MTCs, one at a time,
  times 0.8, 0.9, 1.1 and 1.2: the apex with the reference's optimal switch times and
  with the switch times re-optimised (72 points and the reference, each optimised).
model: revised
sweep:
  factors: [0.8, 0.9, 1.1, 1.2]
  tornado:
    - {properties: [fmax, lce_opt, se_strain], muscles: ALL}

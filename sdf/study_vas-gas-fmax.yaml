# drake_jump sweep: a grid of two properties, re-optimised at every point.
# Run it with `drake-jump study vas-gas-fmax`. Format: drake_jump/studies/sweep.py.
name: vas-gas-fmax
description: >
  Fmax of VAS against Fmax of GAS, each times 0.8 to 1.2 in steps of 0.05 (9 x 9
  points), the switch times re-optimised at every point.
model: revised
sweep:
  grids:
    - name: vas-gas-fmax
      axes:
        - {property: fmax, muscles: VAS, factors: [0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2]}
        - {property: fmax, muscles: GAS, factors: [0.8, 0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2]}

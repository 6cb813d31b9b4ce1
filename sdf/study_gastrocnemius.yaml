# drake_jump study: biarticular versus monoarticular gastrocnemius.
# Run it with `drake-jump study gastrocnemius`. Format: drake_jump/studies/format.py.
name: gastrocnemius
description: >
  GAS as in the model (ankle and knee) versus a monoarticular GAS whose knee terms of
  l_OI are frozen at their value in the start posture, so that it spans the ankle
  only and its length at the start is unchanged. Both optimised.
model: revised
conditions:
  - name: biarticular_gas
    description: the revised set, optimal switch times
    control: optimise
  - name: monoarticular_gas
    description: GAS spans the ankle only, optimal switch times
    manipulations:
      - "monoarticular-gas"
    control: optimise
comparisons:
  - [biarticular_gas, monoarticular_gas]

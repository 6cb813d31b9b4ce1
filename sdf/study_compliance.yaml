# drake_jump study: a sweep of series-elastic (tendon) compliance.
# Run it with `drake-jump study compliance`. Format: drake_jump/studies/format.py.
name: compliance
description: >
  The SE strain at Fmax of all six MTCs (4 % in the model) times 0.5, 0.75, 1, 1.5 and
  2, i.e. SE stiffness times 4, 1.78, 1, 0.44 and 0.25; each condition optimised.
model: revised
conditions:
  - name: compliance_0.5
    manipulations: ["tendon-compliance:ALL:0.5"]
    control: optimise
  - name: compliance_0.75
    manipulations: ["tendon-compliance:ALL:0.75"]
    control: optimise
  - name: compliance_1
    description: the reference compliance
    manipulations: ["tendon-compliance:ALL:1"]
    control: optimise
  - name: compliance_1.5
    manipulations: ["tendon-compliance:ALL:1.5"]
    control: optimise
  - name: compliance_2
    manipulations: ["tendon-compliance:ALL:2"]
    control: optimise
comparisons:
  - conditions: [compliance_0.5, compliance_0.75, compliance_1, compliance_1.5, compliance_2]
    baseline: compliance_1

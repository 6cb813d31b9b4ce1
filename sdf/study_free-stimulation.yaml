# drake_jump study: does the one-switch (bang-bang) stimulation cost height?
# Run it with `drake-jump study free-stimulation`. Format: drake_jump/studies/format.py.
name: free-stimulation
description: >
  Every MTC of an optimised squat jump switches once, from its equilibrium level to
  maximal. Here each model (the revised set, and VAS and RF 20 % stronger) is optimised
  with one switch (bang-bang), with one switch ramped at dSTIM/dt 5/s, and with a free
  stimulation (drake_jump.control.free: a switch time, then a free level on each node of
  a 14 ms grid after it), unlimited and rate-limited at 5/s, each free optimisation warm
  started from its model's one-switch optimum. The free reference is also optimised with
  5, 10 and 40 nodes per MTC (the convergence of the apex with the nodes).
model: revised
optimizer:
  max_evaluations: 5000
  popsize: 24
  seed: 0
fast:
  max_evaluations: 40
  popsize: 8
conditions:
  - name: reference_bang_bang
    description: the revised set, one instant switch per MTC
    control: optimise
  - name: reference_ramp
    description: the revised set, one switch ramped at 5/s
    control:
      optimise: {family: switch_time, ramp_rate: 5}
  - name: reference_free
    description: the revised set, free stimulation, 20 nodes per MTC
    control:
      optimise: {family: free, nodes: 20, initial: reference_bang_bang}
  - name: reference_free_ramp
    description: the revised set, free stimulation at |dSTIM/dt| <= 5/s, 20 nodes per MTC
    control:
      optimise: {family: free, nodes: 20, initial: reference_ramp}
  - name: stronger_bang_bang
    description: VAS and RF 20 % stronger, one instant switch per MTC
    manipulations: ["strengthen:VAS,RF:1.2"]
    control: optimise
  - name: stronger_ramp
    description: VAS and RF 20 % stronger, one switch ramped at 5/s
    manipulations: ["strengthen:VAS,RF:1.2"]
    control:
      optimise: {family: switch_time, ramp_rate: 5}
  - name: stronger_free
    description: VAS and RF 20 % stronger, free stimulation, 20 nodes per MTC
    manipulations: ["strengthen:VAS,RF:1.2"]
    control:
      optimise: {family: free, nodes: 20, initial: stronger_bang_bang}
  - name: stronger_free_ramp
    description: VAS and RF 20 % stronger, free stimulation at |dSTIM/dt| <= 5/s
    manipulations: ["strengthen:VAS,RF:1.2"]
    control:
      optimise: {family: free, nodes: 20, initial: stronger_ramp}
  - name: reference_free_5
    description: the revised set, free stimulation, 5 nodes per MTC
    control:
      optimise: {family: free, nodes: 5, initial: reference_bang_bang}
  - name: reference_free_10
    description: the revised set, free stimulation, 10 nodes per MTC
    control:
      optimise: {family: free, nodes: 10, initial: reference_bang_bang}
  - name: reference_free_40
    description: the revised set, free stimulation, 40 nodes per MTC
    control:
      optimise: {family: free, nodes: 40, initial: reference_bang_bang}
comparisons:
  - name: free_minus_one_switch
    description: free stimulation minus one switch, per model and rate limit
    pairs:
      - {baseline: reference_bang_bang, condition: reference_free, label: "reference"}
      - {baseline: reference_ramp, condition: reference_free_ramp, label: "reference 5/s"}
      - {baseline: stronger_bang_bang, condition: stronger_free, label: "stronger"}
      - {baseline: stronger_ramp, condition: stronger_free_ramp, label: "stronger 5/s"}
  - name: stronger_minus_reference
    description: what strengthening VAS and RF buys, per kind of control
    pairs:
      - {baseline: reference_bang_bang, condition: stronger_bang_bang, label: "bang-bang"}
      - {baseline: reference_ramp, condition: stronger_ramp, label: "ramp 5/s"}
      - {baseline: reference_free, condition: stronger_free, label: "free"}
      - {baseline: reference_free_ramp, condition: stronger_free_ramp, label: "free 5/s"}
  - name: nodes
    description: the free reference with 5, 10, 20 and 40 nodes per MTC, minus one switch
    axis: "nodes per MTC"
    pairs:
      - {baseline: reference_bang_bang, condition: reference_free_5, label: "5", x: 5}
      - {baseline: reference_bang_bang, condition: reference_free_10, label: "10", x: 10}
      - {baseline: reference_bang_bang, condition: reference_free, label: "20", x: 20}
      - {baseline: reference_bang_bang, condition: reference_free_40, label: "40", x: 40}

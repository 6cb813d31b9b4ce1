# drake_jump study: the seed's thought experiment (Bobbert 2009; docs/model.md section 4).
# Run it with `drake-jump study strengthening`. Format: drake_jump/studies/format.py.
name: strengthening
description: >
  VAS and RF strengthened by 20 % (Fmax x 1.2). The stronger model with the reference's
  optimal switch times (starting from the stronger model's own static equilibrium)
  jumps lower than the reference; with re-optimised switch times it jumps higher
  (Bobbert 2009, Table 1).
model: revised
conditions:
  - name: reference
    description: the revised set, optimal switch times
    control: optimise
  - name: stronger_not_reoptimised
    description: VAS and RF 20 % stronger, the reference's switch times
    manipulations:
      - "strengthen:VAS,RF:1.2"
    control:
      reuse: reference
  - name: stronger_reoptimised
    description: VAS and RF 20 % stronger, switch times re-optimised
    manipulations:
      - "strengthen:VAS,RF:1.2"
    control: optimise
comparisons:
  - [reference, stronger_not_reoptimised, stronger_reoptimised]
published:
  source: Bobbert (2009), Table 1 (MTC work, J, both legs) and the efficacy ratios of its text
  conditions:
    reference: {mtc_work_J: [85, 49, 166, 8, 246, 106], total_J: 659, efficacy_ratio: 0.87}
    stronger_not_reoptimised: {mtc_work_J: [70, 28, 189, 26, 232, 106], total_J: 651, efficacy_ratio: 0.86}
    stronger_reoptimised: {mtc_work_J: [86, 51, 184, 12, 243, 106], total_J: 682}

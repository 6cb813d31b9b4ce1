"""Optimal control: the problem over a family's decision variables, the evaluator engines,
parallel evaluation, the optimiser back ends, checkpoints and result records."""

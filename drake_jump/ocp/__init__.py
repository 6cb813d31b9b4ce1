"""Optimal control: decision variables, the problem, optimiser back ends, checkpoints and parallel evaluation."""

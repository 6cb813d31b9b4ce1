"""The compiled fast path: code generated from the symbolic plant, integrator, evaluator."""

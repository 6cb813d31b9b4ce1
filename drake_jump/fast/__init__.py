"""The compiled fast path: code generated from plant.ToSymbolic(), a compiled integrator and its evaluator."""

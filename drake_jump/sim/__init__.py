"""Simulation on the Drake Diagram: systems, the Diagram, the Model, simulate(), evaluator."""

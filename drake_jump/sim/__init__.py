"""Simulation on the Drake Diagram: systems, the Diagram, the Model, simulate() and the Diagram evaluator."""

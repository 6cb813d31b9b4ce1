"""The model: parameter sets, skeleton, muscle physics, equilibrium, manipulations and postures."""

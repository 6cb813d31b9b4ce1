"""Stimulation families: how each MTC's STIM(t) is described, checked, optimised and computed."""

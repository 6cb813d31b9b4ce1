"""Analysis of simulated jumps: energy and work bookkeeping, figures, result files and reports."""

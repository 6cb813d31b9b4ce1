"""Helpers every layer uses: errors, the package version, file writing (atomic writes, JSON conversion, folder swaps), tables and input checks."""

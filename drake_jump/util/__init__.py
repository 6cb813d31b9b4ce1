"""Helpers of every layer: errors, version, checks, file writing, tables, provenance."""

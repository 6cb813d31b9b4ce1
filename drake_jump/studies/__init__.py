"""Studies: the study file format, the runner, its tables and the built-in study files."""

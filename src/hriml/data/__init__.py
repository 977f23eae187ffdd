"""Data: synthetic generators, file loaders, windowing and DataModules."""

"""hriml: model training and evaluation workbench for human-robot interaction."""

__version__ = "0.1.0"

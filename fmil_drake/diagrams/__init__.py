"""Diagram builders: each returns the built ``Diagram`` with handles to its parts and loggers."""

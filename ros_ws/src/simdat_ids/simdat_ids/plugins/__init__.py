"""Detectors as plug-ins: the interface, loading by entry point or ``module:Class``, the
built-in rules as one plug-in."""

"""Text2Robot platform: evolutionary robot design from text.

The ``t2r`` package is a pure library (no Prefect, no MLflow outside ``t2r.tracking``).
"""

__version__ = "0.20.0"

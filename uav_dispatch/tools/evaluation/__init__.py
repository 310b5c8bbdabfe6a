"""Evaluation: dispatch and flight policies on paired, seeded episodes (``uav-dispatch evaluate``,
``uav-dispatch evaluate-fleet``)."""

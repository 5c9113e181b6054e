"""Geometric checks: manipulability (Section 3.1) and collision (Section 3.2)."""

"""Tests of robust_planner/dynamics (the same folder under the package)."""

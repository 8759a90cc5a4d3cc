"""Tests of robust_planner/files (the same folder under the package)."""

"""Tests of robust_planner/ros (the same folder under the package)."""

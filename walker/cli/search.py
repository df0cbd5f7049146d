"""Planner commands (placeholder while the search stack lands)."""

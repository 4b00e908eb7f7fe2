"""Scenario files shipped with rnnctl."""

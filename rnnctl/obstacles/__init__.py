"""Obstacles (§2.1): point sets and shapes, with the nearest point to each critical point."""

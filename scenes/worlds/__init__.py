"""Simulated worlds (PyBullet scenes)."""

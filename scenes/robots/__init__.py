"""Simulated robot models."""

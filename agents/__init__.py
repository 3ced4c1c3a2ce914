"""Operators for the crane environments: scripted responses and stable-baselines3 glue."""

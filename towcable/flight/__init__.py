"""Guided flight: the truth plant in the actual wind, the sensors and the state estimate,
re-planning, Monte Carlo campaigns and the flight's log."""

"""Sensor models of the simulated robot and the readings they produce (DESIGN 15)."""

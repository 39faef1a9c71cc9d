"""Robots: the robot-client REST API, the client SDK, learning and simulated robots."""

"""Seeing a run: offscreen pictures and videos of the robot, and the interactive viewer."""

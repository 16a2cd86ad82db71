"""Trim of the composed system: kinematics, solver, the seed's phases."""

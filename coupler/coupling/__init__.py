"""The fluid-DEM exchange: local averaging (interpolation.py), the force laws (forces.py) and
the coupling step (step.py)."""

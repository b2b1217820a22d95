"""The scene layer: the schema (schema.py), loading and checks (load.py), values derived once
(derived.py), the DEM section (dem.py), the size budget (budget.py)."""

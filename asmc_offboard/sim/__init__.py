"""Simulation and analysis: the paper's scenarios, the batch simulator's sweep and tuning, the
metrics and figures, and `VehicleSim` (the simulated vehicle behind the mock)."""

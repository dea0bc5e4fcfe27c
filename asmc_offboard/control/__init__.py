"""The controller as objects: `OuterAsmc` / `InnerAsmc` (asmc.py) on the compiled core's
kernels, and the reference trajectories (trajectories.py) that missions and scenarios share."""

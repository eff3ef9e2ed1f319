"""PreAfford's networks and their PointNet++ backbone: Flax modules and pure geometry of point arrays, nothing of the simulator."""

"""The pybullet world: terrain library, world specs, the Husky-like robot, its sensors, drivers and bag writer."""

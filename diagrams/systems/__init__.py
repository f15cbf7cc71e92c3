"""The Drake blocks of the simulated robot and its world: the plant, sensors, controllers,
trajectories, prescribed contact forces, and the measurement chain that wires sensors to filters."""

"""The model: robots, reference trajectories, the controller's stability and the scenario."""

"""The synthetic driving world: roads, cameras, trajectories, GPS, renderer and ground truth."""

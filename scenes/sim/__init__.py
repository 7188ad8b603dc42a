"""PyBullet simulation: the world clock and physics client, simulated robots and sensors."""

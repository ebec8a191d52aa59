"""The cart's robot description: the URDF every package reads its geometry from."""

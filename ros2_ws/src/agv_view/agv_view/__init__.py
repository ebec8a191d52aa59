"""A live view of the stack in Foxglove: the scene, the camera, frames and plots over WebSocket."""

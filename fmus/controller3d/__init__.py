"""The spatial payload controller: the planar design extended to 3D (roll loop for the lateral swing, yaw held)."""

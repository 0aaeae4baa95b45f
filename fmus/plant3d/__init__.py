"""The spatial (8-DOF) quad-payload plant: derivation, generated equations, pure model."""

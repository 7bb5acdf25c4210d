"""The double peg-in-hole simulator (pymunk), registered as gymnasium environments."""

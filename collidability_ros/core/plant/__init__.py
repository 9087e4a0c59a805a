"""The simulated arm: Pinocchio forward dynamics integrated at a fixed time step."""

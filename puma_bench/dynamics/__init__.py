"""Closed-loop simulation: the Pinocchio reference and the numba kernel."""

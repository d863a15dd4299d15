"""Solvers of the two-point boundary-value problem of one time step (eqs. 50-52)."""

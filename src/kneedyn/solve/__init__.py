"""Solvers: the paper's Newmark/Newton-Raphson stepper and an independent reference."""

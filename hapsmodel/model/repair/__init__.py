"""Repair of infeasible configurations: the nearest feasible configuration (closed form, IPOPT with
user constraints) and the batched first-order projection steps on constraint rows assembled from
per-constraint programs.
"""

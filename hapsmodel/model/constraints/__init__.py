"""Named constraints: ``ConstraintSet`` and the shipped constraint factories, one CasADi comparison
compiled with its violation amount, the built-in constraints of a region, and the replay of CasADi
SX functions in numba.
"""

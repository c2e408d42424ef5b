"""The modeling object: ``PlacementProblem`` with its region, search chart, candidate grid,
populations and the convex relaxation; the objective kernels (``objective/``), the named constraints
(``constraints/``) and the repair of infeasible configurations (``repair/``).
"""

"""Results, values only: ``Result`` and result files, the Pareto set as a pandas table, the
plain-value summaries and text tables, the figures of a solver comparison and its summary files, and
finding and checking the scenario a result file was made for.
"""

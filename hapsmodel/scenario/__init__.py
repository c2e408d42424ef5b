"""Scenario data, built once by ``hapsmodel build``: the build spec and its TOML file, the build
pipeline, the city models (``cities/``), street receivers, skyline masks and structure silhouettes,
satellite geometry and the worst-snapshot selection, the problem settings and the ``Scenario``
itself.
"""

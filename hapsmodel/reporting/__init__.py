"""Reports of runs and comparisons: figures, ``report.md`` and a self-contained
``report.html`` (:func:`make_report`, the library side of ``hapsmodel report``)."""

from hapsmodel.reporting.report import ReportOutcome, make_report

__all__ = ["ReportOutcome", "make_report"]

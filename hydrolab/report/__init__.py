"""The reproduction report: what notebooks declare (:func:`figure`, :func:`table`,
:func:`claim`), the run mode every notebook honours (:func:`mode`, :func:`by_mode`), headless
notebook execution and the HTML build (:mod:`hydrolab.report.build`)."""

from hydrolab.report.mode import by_mode, mode
from hydrolab.report.register import claim, figure, table

__all__ = ["by_mode", "claim", "figure", "mode", "table"]

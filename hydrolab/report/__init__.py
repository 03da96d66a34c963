"""The reproduction report: what notebooks declare (:func:`figure`, :func:`table`,
:func:`claim`), headless notebook execution and the HTML build (:mod:`hydrolab.report.build`)."""

from hydrolab.report.register import claim, figure, table

__all__ = ["claim", "figure", "table"]

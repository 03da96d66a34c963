"""Session-wide test set-up: a notebook executed by several tests (its own test, the report
build) runs once per session (:func:`hydrolab.report.notebooks.memoize`)."""

from hydrolab.report.notebooks import memoize

memoize(True)

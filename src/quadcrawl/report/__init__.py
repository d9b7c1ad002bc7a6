"""``quadcrawl report``: every experiment, the scenario matrix and the bench on one HTML page.

:func:`build_report` runs (or reuses, see :mod:`quadcrawl.report.provenance`) each part into a folder and
writes ``index.html`` there from the Jinja2 templates in ``templates/``; the images sit beside the page.
"""

from quadcrawl.report.build import QUICK_BENCH_S, QUICK_SCENARIO_S, Report, build_report, check_out_dir, parse_names

__all__ = ["QUICK_BENCH_S", "QUICK_SCENARIO_S", "Report", "build_report", "check_out_dir", "parse_names"]

"""The report's sections, one module each; importing this package registers them (`registry.section`) in the
order the report shows them, which is the order of the imports below."""

from harness.report.sections import headline  # noqa: F401
from harness.report.sections import run  # noqa: F401
from harness.report.sections import table1  # noqa: F401
from harness.report.sections import phases  # noqa: F401
from harness.report.sections import builders  # noqa: F401
from harness.report.sections import timing  # noqa: F401
from harness.report.sections import equality  # noqa: F401
from harness.report.sections import runtime_error  # noqa: F401
from harness.report.sections import stability  # noqa: F401
from harness.report.sections import gallery  # noqa: F401
from harness.report.sections import leaves  # noqa: F401
from harness.report.sections import machine  # noqa: F401
from harness.report.sections.registry import SECTIONS, ReportContext, SectionSpec, section

__all__ = ["SECTIONS", "ReportContext", "SectionSpec", "section"]

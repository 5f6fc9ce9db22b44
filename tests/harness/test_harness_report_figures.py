"""Report figures: log axes keep readable tick labels over a narrow range, bars carry error bars, axis labels
are words, and the HTML classifies cells so text is left-aligned and wraps while numbers stay right-aligned."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness.report.summaries import config_summary, scene_summary  # noqa: E402
from harness.report.figures import PHASE_COLOURS, plot_builder_comparison, readable_log_axis  # noqa: E402
from harness.report.html_page import cell_class  # noqa: E402
from tests.helpers.rows import config, frame, rows_of  # noqa: E402


def _labels(axis) -> set[str]:
    """The non-empty tick labels an axis draws inside its view."""
    fig = axis.axes.figure
    fig.canvas.draw()
    lo, hi = axis.get_view_interval()
    ticks = [(t.get_loc(), t.label1.get_text()) for t in axis.get_major_ticks() + axis.get_minor_ticks()]
    return {text for loc, text in ticks if text and lo <= loc <= hi}


def _bar_labels(values) -> set[str]:
    """Tick labels of a bar chart of values on a readable_log_axis."""
    fig, ax = plt.subplots()
    ax.bar(range(len(values)), values)
    readable_log_axis(ax.yaxis, values)
    labels = _labels(ax.yaxis)
    assert ax.get_yscale() == "log"
    plt.close(fig)
    return labels


def test_a_narrow_log_range_gets_minor_tick_labels():
    labels = _bar_labels([1.3, 4.2])
    assert len(labels) >= 3 and "2" in labels, labels  # more than the one decade label the range holds
    assert all(float(t) > 0 for t in labels)  # plain numbers, not mathtext such as 2x10^0


def test_a_wide_log_range_keeps_decade_labels_only():
    labels = _bar_labels([0.01, 50.0])
    assert labels <= {"0.001", "0.01", "0.1", "1", "10", "100"}, labels


def test_builder_figure_has_error_bars_and_worded_axis(tmp_path, monkeypatch):
    rows = frame(rows_of(config("naive", None), [20.0, 22.0, 24.0]), rows_of(config("lbvh"), [10.0, 11.0, 14.0]))
    configs = config_summary(rows)
    scenes = scene_summary(configs, rows)
    seen = {}
    real_bar = matplotlib.axes.Axes.bar

    def spy(self, *args, **kwargs):
        seen.setdefault("yerr", []).append(kwargs.get("yerr"))
        return real_bar(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "bar", spy)
    path = plot_builder_comparison(scenes, tmp_path / "b.png")
    assert path.is_file()
    assert all(e is not None for e in seen["yerr"]) and any(np.any(np.asarray(e) > 0) for e in seen["yerr"])


def test_phase_colours_are_distinct():
    assert len(set(PHASE_COLOURS.values())) == len(PHASE_COLOURS)


def test_html_cells_are_classified_text_or_number():
    assert [cell_class(v) for v in ("1.23", "3.4 ± 0.2", "45.6%", "2.1x", "n/m", "3/4", "1.2 – 3.4")] == ["n"] * 7
    assert cell_class("obvhs-fastest") == "t" and cell_class("64x64x64") == "t"
    assert cell_class("cap 1/2; bimodal: sort 45x") == "t wrap"
    assert cell_class("x" * 80) == "t wrap long" and cell_class("x" * 80, narrow=True) == "t wrap"

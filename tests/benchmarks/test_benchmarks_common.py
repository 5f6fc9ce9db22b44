"""The benchmarks' shared helpers: median/IQR, the machine record and the JSON envelope, and that the
report reads accuracy metadata written before the envelope and with it."""

import json
import math

import pytest

from benchmarks.common import envelope, machine_record, median, median_iqr, write_json
from harness.report.provenance import origin_of
from tests.helpers import REPO_ROOT as ROOT


def test_median_and_iqr():
    assert median([3, 1, 2]) == 2.0 and isinstance(median([1, 2]), float)
    assert math.isnan(median([]))
    assert median_iqr([1.0, 2.0, 3.0, 4.0, 5.0]) == (3.0, 2.0)
    assert all(math.isnan(v) for v in median_iqr([]))


def test_envelope_keys_and_machine(tmp_path):
    path = write_json(tmp_path / "sub" / "b.json", "engine", {"rows": [{"ms": 1.5}]}, backend="cpu")
    data = json.loads(path.read_text())
    assert data["bench"] == "engine" and data["format"] == 1 and data["rows"] == [{"ms": 1.5}]
    assert {"command", "commit", "dirty"} <= set(data)
    machine = data["machine"]
    # the keys the engine benchmarks wrote before the envelope, and the results store's machine fields
    assert {"platform", "python", "backend", "device", "threads"} <= set(machine)
    assert {"hostname", "cpu", "machine_id"} <= set(machine) and machine["backend"] == "cpu"
    assert "backend" not in machine_record()
    with pytest.raises(ValueError, match="envelope"):
        envelope("engine", {"machine": {}})


def test_report_reads_old_and_new_meta(tmp_path):
    """The report's accuracy origin line reads reports/accuracy/meta.json (before the envelope) and an
    envelope written now."""
    old = origin_of(ROOT / "reports" / "accuracy" / "error_sweep.json")
    assert "commit " in old and "unknown device" not in old and "unknown platform" not in old
    write_json(tmp_path / "meta.json", "error_sweep", {"datasets": ["nbody"], "size": 32}, backend="cpu")
    new = origin_of(tmp_path / "error_sweep.json")
    assert "unknown device" not in new and "unknown platform" not in new and "32^3" in new

"""Accuracy and stability: the float64 reference renderer (`reference_renderer`), image error metrics
(`image_metrics`), image equality with difference images (`image_compare`), the run-time-against-error
sweep (`error_sweep`) and the adversarial stress cases with their stability table (`stress`,
``python -m harness.accuracy.stress``).

Imports: engine, baselines and datasets_gen; never harness.run or harness.report.
"""

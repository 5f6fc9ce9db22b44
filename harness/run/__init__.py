"""Running a suite: what to measure (`suite`, the TOML suites in harness/suites), how to time it
(`timing`), where it ran (`machine_info`), measuring it serially (`runner`) or on Dask workers
(`cluster`), the Parquet results store (`results_store`) and comparing two runs (`compare`).

Imports: engine, baselines, datasets_gen and harness.accuracy (image equality, the reference); never
harness.report.
"""

"""Benchmarks: scripts that measure and print ratios taken in the same run (not tests; nothing is asserted).

Each is a module run as ``python -m benchmarks.<name>``:

- ``engine``: per-phase build times, bricks/s, naive vs BVH render time, copy/sort ceilings and the
  memory-floor rows, on one backend;
- ``gpu``: every GPU target in one run with PASS/MISS (``python -m benchmarks.gpu``, as every benchmark);
- ``path_choice``: fits the render-path cost model and checks the automatic choice;
- ``shapes``: the tree shapes' counters per ray and CPU render times against the binary tree;
- ``structures``: LBVH shapes, PLOC and cell grids (rebuild, SAH, render, per-ray counters);
- ``profile_kernels``: the kernels Nsight Compute profiles (``.ci/device_check.sh`` step ``profile``);
- ``builders``: every registered builder over the same brick sets;
- ``generate``: dataset generation speed;
- ``thread_pools``: whether a CPU build's phases depend on what ran before in the process;
- ``vtk_compare``: VTK's fixed-point CPU ray caster against our naive and default renders (issue 27's targets);
- ``error_sweep``: run time against error and the stability table, into reports/accuracy/.

They share one median/IQR helper, one machine record and one JSON envelope (``benchmarks.common``).

JSON envelope (format 1). A benchmark's JSON file is one object::

    {
      "bench":   "engine",              # the module name under benchmarks
      "format":  1,                     # this envelope's version
      "command": "python -m benchmarks.engine --backend cpu",
      "machine": {...},                 # benchmarks.common.machine_record(backend)
      "commit":  "<git HEAD>", "dirty": false,
      ...                               # the benchmark's own keys: "rows", "fit", "summary", ...
    }

``machine`` holds the results store's machine fields (``hostname``, ``cpu``, ``cpu_count``,
``engine_threads``, ``gpu``, ``gpu_driver``, ``backends``, ``os``, ``machine_id``), ``platform``,
``python`` and, for the backend measured, the engine's ``device_info`` keys (``backend``, ``device``,
``threads``). Files written before the envelope (reports/bench/*.json, reports/accuracy/meta.json)
have no ``bench``/``format`` key; their ``machine`` already held ``platform``/``python`` and the
``device_info`` keys (or ``cpu`` as the device_info dict), and their own keys sit at the top level
as now, so a reader of those keys reads both. Medians and IQRs are ``benchmarks.common.median`` and
``median_iqr`` over the repeats after the warm-up.

Layering: benchmarks sit on top, beside the harness; they import datasets_gen, engine, baselines and
the harness, and nothing below imports them, not even the ``bvhbench`` command: each runs as
``python -m benchmarks.NAME`` (tests/test_repo_hygiene.py checks imports and ``importlib`` loads).
"""

"""bvhbench harness: suites, runner, timing, image comparison, results store, reports and the CLI."""

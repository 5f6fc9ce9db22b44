"""bvhbench harness, by job: `run` (suites, timing, runner, cluster, results store, compare), `report`
(the HTML/Markdown report), `accuracy` (reference renderer, metrics, image equality, error sweep, stress
cases), and the `bvhbench` command (`cli`, `run_cli`, `datasets_cli`, `demo`)."""

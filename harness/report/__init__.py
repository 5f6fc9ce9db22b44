"""Reporting: the HTML/Markdown report of a results store.

`writer` summarises the rows (`summaries`) and calls every section of `sections` (one module each, registered
with `@section`); sections format through `formatting` and `spread`, read counters and tree statistics through
`counters`, say where outside numbers come from through `provenance`, and add blocks to the document model
(`document`, written by `html_page` and `to_markdown`). Figures: `figures`, `accuracy_figures` (one style per
builder, `builder_style`), the pyvista leaves view `leaves_view`; timing statistics: `stats`.

Imports: engine (phase names, the default tree shape), datasets_gen (preset bands), harness.run (the results
store, timing policy) and harness.accuracy (the study's rows and stress cases); it reads stored measurements and
never measures.
"""

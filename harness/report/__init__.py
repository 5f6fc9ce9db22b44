"""Reporting: the HTML/Markdown report of a results store (`writer`: summaries, sections and
`write_report`), the document model both writers walk (`document`, `html_page`), its figures
(`figures`, `accuracy_figures`, the pyvista leaves view `leaves_view`) and timing statistics (`stats`).

Imports: engine (the phase names), harness.run (the results store, timing policy) and the accuracy
study's rows; it reads stored measurements and never measures.
"""

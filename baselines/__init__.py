"""Baselines: naive marcher wrapper, Embree (embreex) builder, obvhs Rust binary wrapper."""

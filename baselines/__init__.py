"""Baselines: naive marcher wrapper, Embree (embreex) builder, obvhs Rust binary wrapper.

Every builder sits behind one call (``baselines.registry``)::

    from baselines import registry
    from baselines.render_build import render_build

    result = registry.build("obvhs-medium", volume, tf, mode="range")   # BuildResult
    result.build_ms, result.timings_ms, result.stats
    image, info = render_build(result, volume, tf, camera)              # same image as naive; FrameInfo

Modules:

- ``registry``: builders by name (``naive``, ``lbvh``, ``embree``, ``obvhs-fastest``,
  ``obvhs-fast``, ``obvhs-medium``, ``obvhs-slow``) returning ``BuildResult``;
- ``render_build``: one frame with any result (tree, Embree brick lists, or naive), its ``FrameInfo``;
- ``embree``: Embree's SAH BVH over the brick boxes and the front-to-back brick enumeration;
- ``brick_sequences``: the per-ray brick-list rule (shared with the engine) and its
  brute-force reference, as ``engine.BrickSequence``;
- ``obvhs``: builds and runs the ``obvhs_bvh`` Rust crate (``baselines/obvhs_bvh``) and
  imports its Bvh2 as an ``engine.Tree``;
- ``embree_sah``: Embree's own SAH BVH (``rtcBuildBVH``), imported as an ``engine.Tree``;
- ``vtk_fixed_point``: VTK's fixed-point CPU ray caster on the same volume, transfer function, step and
  camera, an external reference renderer (not in the registry: its image is not ours);
"""

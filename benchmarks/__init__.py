"""localshade benchmarks: the local renderer against the visibility floor, Mitsuba ``direct`` and
NumPy, measured side by side in one process.  Entry point: ``benchmarks/run.py`` (``make bench``,
``make bench-quick``); results in ``reports/bench/latest.json``; see ``benchmarks/README.md``.

=================  ==========================================================================
``run``            command line: private kernel cache, JSON (atomic), table, exit status
``harness``        one run for a configuration → the JSON document; the printed table
``modes``          sizes of ``quick``, ``full`` and ``tiny`` (the smoke test)
``scene``          the benchmark scene built in Python (tessellated blob, ground, k point lights)
``timing``         clocks (``dr.sync_thread``), interleaving, cold/warm kernel cache, machine
``measure``        the headline ratios and the light-sweep recompile check
``numpy_shading``  the NumPy baseline, the hit-data probe and the Dr.Jit shading it is held to
``scaling``        resolution / lights / triangles / shading curves, ``check`` wall time, plot
=================  ==========================================================================
"""

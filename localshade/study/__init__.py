r"""Parameter studies: sweep any local-model setting or scene parameter over a grid, scene by scene.

A study renders every **cell** of a grid — one scene × one combination of grid values — with the
local model, compares it with the Mitsuba reference of the same scene, parameters, spp, seed and
resolution (registered sample for sample), and tabulates the metrics.  It answers questions like
"how does the error of the textbook specular term grow with the exponent, per shading mode?" or
"how fast does flat shading converge with tessellation?".

Study file (TOML)
-----------------
.. code-block:: toml

    # exponent.toml — paths are relative to this file's folder
    [study]
    name = "exponent"                     # required
    scenes = ["../mitsuba_scenes/glossy_sphere.xml"]   # required (or top-level `scenes = [...]`)
    spp = 8                               # both renders (default: the scene's sampler)
    seed = 0
    resolution = "64x32"                  # or [64, 32] (default: the scene's film)
    reference = "direct"                  # Mitsuba integrator of the reference: direct | path
    metrics = ["relmse", "rmse", "flip"]  # table/plot metrics (or top-level `metrics = [...]`)
    ladder = true                         # also run the exactness ladder per (scene, params, shading)

    [grid]                                # axis -> list of values; cells = scenes × product
    model = ["textbook", "physical"]      # local-model presets
    shading = ["flat", "gouraud", "phong"]
    "param.exponent" = [1, 10, 100, 1000] # XML $exponent (dotted keys work too: param.exponent = …)
    "set.specular" = ["phong", "blinn"]   # any LocalModel field (localshade.local.config)

    [set]                                 # fixed local-model overrides for every cell
    specular_cosine = false
    [params]                              # fixed XML $parameters for every cell
    segments = 32

``[study]`` keys
~~~~~~~~~~~~~~~~
==================  =====================  =====================================================
key                 type                   meaning (default)
==================  =====================  =====================================================
``name``            string, required       names the study in tables, plots and the report
``description``     string                 free text for the report (``""``)
``scenes``          array of strings       scene files, relative to the study file; required
``spp``             integer 1 … 2²⁰        samples per pixel of both renders (the scene's own)
``seed``            integer 0 … 2³¹−1      sampler seed of both renders (``0``)
``resolution``      ``"WxH"`` | [W, H]     film size (the scene's own)
``reference``       string                 ``"direct"`` | ``"path"`` (``"direct"``)
``model``           string                 preset of cells without a ``model`` axis
                                           (``"physical"``)
``metrics``         array of strings       of :data:`localshade.measure.compare.METRIC_KEYS`
                                           (:data:`DEFAULT_METRICS`)
``layers``          array of strings       layers compared besides the beauty, e.g.
                                           ``["light_key"]`` (local per-light layers follow; the
                                           reference has them for scenes with several delta
                                           lights); ``[]``
``noise_floor``     boolean                render a second reference (seed + 1) per reference
                                           and report each metric's noise floor (``true``)
``ladder``          boolean                run the exactness ladder (``false``)
``unsupported``     string                 ``"error"`` | ``"mask"`` (``"error"``)
``save_images``     boolean                keep each cell's local render as
                                           ``cells/<hash>.exr`` for the report (``true``)
``report_cases``    integer ≥ 0            cells shown with image panels in the report (24)
==================  =====================  =====================================================

``[grid]`` keys: ``model`` (preset names), ``shading`` (``unlit|flat|gouraud|phong``; the same as
``set.shading``, give one), ``set.<field>`` (a :class:`~localshade.local.config.LocalModel` field, or
``set.attenuation.<light_id>`` / ``set.flaps.<light_id>``; values as :func:`~localshade.local.config.
apply_overrides` takes them, e.g. ``[[1, 0, 0.1], "physical"]`` for attenuation), ``param.<name>``
(an XML ``$name`` the scene uses: strings, integers, floats or booleans).  Every list is non-empty
and without repeats.  An empty ``[grid]`` gives one cell per scene.

Every problem is an :class:`~localshade.errors.InputError` with one line naming the file and the
key, with a did-you-mean for misspelt keys and values::

    exponent.toml: [grid] key 'shadng': unknown grid axis (did you mean 'shading'?)

Outputs (``--out DIR``)
-----------------------
::

    DIR/study.json            the study as parsed (settings, axes, cells)
    DIR/results.csv           the tidy table (below)
    DIR/results.json          the same rows plus the study's settings
    DIR/plots/*.png           metric vs each numeric axis; bars for categorical grids; ladders
                              (written by ``localshade study``, :mod:`localshade.report.plots`)
    DIR/index.html, report/   the HTML report (``localshade study`` without ``--no-report``)
    DIR/cells/<hash>.json     one finished cell (metrics, full comparison, settings, timings)
    DIR/cells/<hash>.exr      its local render (``save_images``)
    DIR/references/           the reference cache (:mod:`localshade.reference.cache` layout: one
                              entry per reference and per seed + 1 noise-floor reference), unless
                              ``--cache DIR`` names another (e.g. the one ``check`` uses)
    DIR/ladders/<hash>.json   ladders (``ladder = true``)
    DIR/failures.json         cells that raised, one line each (only when some did)

**The table is tidy — one row per cell × layer × metric** (an observation is one number), with
columns ``study, cell, scene, <one column per grid axis>, layer, metric, value, noise_floor,
better``.  ``cell`` is the first 12 hex digits of the cell's hash; ``layer`` is ``beauty`` or a
compared layer; ``noise_floor`` is the same metric between the reference and its seed + 1 twin
(empty without one); ``better`` says whether lower or higher is better.  Non-finite values are
written ``inf``/``nan`` (in JSON as the strings ``"inf"``, ``"nan"``).  This shape goes straight
into pandas/seaborn (``hue=`` any axis) and into spreadsheets' pivot tables.

Resuming and sharing
--------------------
A cell's **hash** covers everything its numbers depend on: the scene's content and every file it
loads (:func:`localshade.reference.cache.scene_fingerprint`), the XML parameters, the fully resolved local
model, spp, seed, resolution, reference integrator, compared layers, the unsupported rule and the
software versions — not the study's name or axis names, so equal cells of different studies share
results.  A finished cell is ``cells/<hash>.json``, written atomically after its EXR; with
``--resume`` (the default) such cells are read back, not recomputed.  References come from the
reference service (:mod:`localshade.reference.service`, ``docs/design.md`` §7) — the same key
``check`` computes for the same scene, parameters, spp, seed, resolution, integrator and
**tessellation** (a cell with ``set.tessellate = N`` is compared with a reference of the
tessellated scene, as in ``check``) — rendered **once** per key and shared by all cells of it.

Execution
---------
``jobs == 1``: in this process.  ``jobs > 1``: a :class:`~concurrent.futures.ProcessPoolExecutor`
(spawn context; each worker calls :func:`localshade.plugins.ready` and gets ``cores // jobs`` Dr.Jit
threads).  ``scheduler``: a Dask distributed cluster (``dask.distributed.Client(address)``), the
same task functions submitted with ``client.submit``; references are futures that cells depend on,
so Dask ships a reference to the workers that need it; the scheduler is reached before anything
is written.  Results come back to this process, which alone writes files.  A cell that raises is
recorded in ``failures.json``; the others go on; the run then raises :class:`InputError` (the CLI
exits 2, one line naming the first failure and ``failures.json``) after writing the table of
finished cells.

Modules: :mod:`~localshade.study.grid` (file → cells), :mod:`~localshade.study.store` (the
folder), :mod:`~localshade.study.schedulers` (pool, Dask), :mod:`~localshade.study.table` (the
tidy table), :mod:`~localshade.study.runner` (:func:`~localshade.study.runner.run_study`).
"""

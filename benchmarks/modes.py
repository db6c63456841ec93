"""Benchmark sizes: ``quick`` (``make bench-quick``, < 3 min on 2 cores), ``full`` (``make bench``)
and ``tiny`` (the smoke test: seconds, numbers meaningless).

The ratios are defined at the headline sizes (1024², 100k triangles, 4 point lights, 1 spp) in
both ``quick`` and ``full``; ``full`` repeats more, converges at a higher resolution and adds the
scaling curves and the ``localshade check`` wall time.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace


@dataclass(frozen=True)
class BenchConfig:
    mode: str
    resolution: int = 1024            # square film of the headline ratios
    triangles: int = 100_000
    lights: int = 4
    warm_reps: int = 9                # interleaved warm repetitions (medians reported)
    cold_reps: int = 3                # interleaved cold repetitions
    e2e_reps: int = 3                 # end-to-end render_local / render_frame repetitions
    numpy_reps: int = 9
    # convergence (direct_over_local_converged)
    conv_resolution: int = 128        # square film of the spp search
    conv_ref_spp: int = 4096          # high-spp reference of each renderer
    conv_max_spp: int = 512           # doubling stops here; beyond, relMSE ∝ 1/spp is extrapolated
    conv_target: float = 1e-4         # relMSE target
    conv_time_reps: int = 3
    rss_resolution: tuple[int, int] = (1920, 1080)
    rss: bool = True
    sweep_values: int = 3             # renders of the light-parameter sweep (recompile check)
    multipass_spp: int = 64           # render_local overhead around several passes
    multipass_reps: int = 2
    scaling: bool = False
    scaling_reps: int = 3
    scaling_resolutions: tuple[int, ...] = (256, 512, 1024, 2048)
    scaling_lights: tuple[int, ...] = (1, 4, 16, 64, 256, 1024)
    scaling_lights_resolution: int = 1024  # local render vs light count (1024 lights: ~2-7 s a render)
    scaling_lights_heavy: int = 64         # counts above this get scaling_lights_heavy_reps warm rounds
    scaling_lights_heavy_reps: int = 3
    scaling_ref_resolution: int = 256      # the one-pass reference vs light count
    scaling_triangles: tuple[int, ...] = (1_000, 10_000, 100_000, 1_000_000)
    scaling_shading: tuple[str, ...] = ("flat", "gouraud", "phong")
    check: bool = False
    # scale (benchmarks/scale.py)
    warm_reps_slow: int = 3           # warm rounds of the slower scale comparisons
    scale_cold_reps: int = 3          # cold rounds of the scale comparisons (each compiles from scratch; median)
    ref_resolution: int = 256         # reference_256_over_4_lights
    ref_spp: int = 1
    ref_lights: int = 256
    ref_triangles: int = 20_000
    ref_audit_lights: tuple[int, ...] = (4,)    # per-emitter path timed once each ("before")
    cli_reps: int = 2                 # cli_over_mitsuba_executable rounds
    exr_reps: int = 1
    big: bool = True                  # rss_1m_tris_over_mitsuba and time vs floor
    big_triangles: int = 1_000_000
    big_resolutions: tuple[tuple[int, int], ...] = ((1920, 1080),)
    big_reps: int = 2
    compile_resolution: int = 256     # cold_compile_256_over_4_lights
    compile_lights: int = 256
    dask: bool = False                # dask_2_over_1_workers
    dask_resolution: int = 96
    dask_spp: int = 16
    notes: tuple[str, ...] = field(default_factory=tuple)


QUICK = BenchConfig(mode="quick")

FULL = replace(QUICK, mode="full", warm_reps=15, cold_reps=5, e2e_reps=5, numpy_reps=5,
               conv_resolution=256, conv_ref_spp=16384, conv_max_spp=4096, conv_time_reps=5,
               sweep_values=5, scaling=True, scaling_reps=5, check=True,
               warm_reps_slow=5, scale_cold_reps=3, ref_audit_lights=(4, 256), cli_reps=5, exr_reps=5, big_reps=3,
               big_resolutions=((1920, 1080), (3840, 2160)), dask=True)

TINY = replace(QUICK, mode="tiny", resolution=64, triangles=2_000, warm_reps=1, cold_reps=1, e2e_reps=1,
               numpy_reps=1, conv_resolution=16, conv_ref_spp=16, conv_max_spp=2, conv_time_reps=1,
               rss_resolution=(64, 36), sweep_values=2, multipass_spp=4, multipass_reps=1, scaling_reps=1, scaling_resolutions=(32, 48),
               scaling_lights=(1, 17), scaling_lights_resolution=32, scaling_lights_heavy=8,
               scaling_lights_heavy_reps=1, scaling_ref_resolution=16, scaling_triangles=(500, 2_000), scaling_shading=("flat", "phong"),
               warm_reps_slow=1, ref_resolution=32, ref_lights=16, ref_triangles=2_000, cli_reps=1, exr_reps=1,
               big_triangles=20_000, big_resolutions=((64, 36),), big_reps=1, compile_resolution=32,
               compile_lights=16, dask_resolution=16, dask_spp=2)

MODES = {"quick": QUICK, "full": FULL, "tiny": TINY}

"""Fitting the local model to the reference by differentiating the Dr.Jit renderer.

* :mod:`~localshade.fit.parameters` — what may be fitted (Kd, Ks, n, light intensity), start
  values, valid ranges and their projections;
* :mod:`~localshade.fit.losses` — the comparison metrics as differentiable Dr.Jit losses;
* :mod:`~localshade.fit.core` — :func:`fit_scene` (Adam through the local integrator) and
  :func:`render_with_parameters`; :class:`Objective` (the loss as a function of the tables);
* :mod:`~localshade.fit.cell` — :func:`fit_cell`, a study cell with mapped and fitted errors.
"""
from localshade.fit.cell import fit_cell
from localshade.fit.core import FitResult, Objective, fit_scene, render_with_parameters

__all__ = ["FitResult", "Objective", "fit_cell", "fit_scene", "render_with_parameters"]

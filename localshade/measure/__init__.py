"""Measuring: image metrics with their formulas (``metrics``: relMSE, PSNR, FLIP …), reference-vs-test
comparisons with masks and noise floors (``compare``) and the exactness ladder (``ladder``)."""

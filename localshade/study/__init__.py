"""Accuracy studies: grid sweeps over scenes and model settings (``runner``) and their plots
(``plots``)."""

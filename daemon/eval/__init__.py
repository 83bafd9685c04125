"""Evaluations (``helideck eval NAME``): experiments in the built-in simulator that reproduce the thesis' chapter 5."""

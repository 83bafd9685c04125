"""Benchmarks behind ``helideck bench NAME``: each module has ``add_arguments(parser)`` and ``run(args) -> dict``.

Benchmarks print figures; they do not pass or fail. Speeds are compared as
ratios measured in one run on the same input.
"""

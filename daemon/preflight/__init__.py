"""The go/no-go before take-off: `helideck preflight` and ``GET /api/preflight`` run the same checks on the live link.

:mod:`.measure` gathers the evidence from a running :class:`~daemon.runtime.FlightDaemon`
(windows its streams keep, two probes of the drone), :mod:`.checks` judges
it against ``[preflight]`` with no I/O, :mod:`.runner` ties them together
and keeps the latest verdict for the take-off warning.
"""

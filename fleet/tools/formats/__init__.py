"""The two file formats a run is written in, each with its home in this wing.

``mcaplog`` and ``runmeta`` are the only modules that import ``mcap`` (the run's log: every wire message
verbatim plus the Foxglove view channels; ``runmeta`` reads the metadata the recorder writes, without
the messages, numpy or the wire code); ``rerun_log`` is the only module that imports ``rerun`` (the live
viewer and ``.rrd`` recordings). They stand on ``observe`` alone.

:class:`NotMcapError` lives here, not in ``mcaplog``, so that ``fleet`` can catch it without importing
mcap (and numpy) for a command that reads no log.
"""


class NotMcapError(Exception):
    """The file is not an MCAP log (no MCAP magic at its start)."""

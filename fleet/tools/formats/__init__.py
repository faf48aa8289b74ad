"""The two file formats a run is written in, each with one home.

``mcaplog`` is the only module that imports ``mcap`` (the run's log: every wire message verbatim plus the
Foxglove view channels); ``rerun_log`` is the only module that imports ``rerun`` (the live viewer and
``.rrd`` recordings). Both stand on ``observe`` alone.
"""

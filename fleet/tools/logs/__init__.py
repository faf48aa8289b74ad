"""What a finished run's log is good for: ``replay`` (onto zenoh, into rerun, or into an ``.rrd``) and
``info`` (the summary, channels and damage of an MCAP log)."""

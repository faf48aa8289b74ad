"""One fleet run, from parsed options to the summary.

``options`` holds :class:`RunOptions`, built and checked once where the command line is parsed;
``children`` the processes of a run; ``router`` the embedded zenoh router with its security, built in one
step; ``faults`` the configured stops and kills; ``summary`` what the run prints at the end; ``launcher``
puts them together; ``pool`` keeps fleets alive between an experiment's trials; ``join`` starts
controllers on another machine.
"""

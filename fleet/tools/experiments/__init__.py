"""The paper's experiments as runs: ``runner`` expands an experiment file into trials (each a real fleet),
``report`` and ``stats`` turn the trials' rows into tables, tests and plots against the paper's published
numbers (``paper.yaml``), and ``bench`` times whole fleets (``fleet bench fleet``)."""

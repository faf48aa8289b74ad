"""Processes that read the whole run off the bus without taking part in it.

``tap`` is the shared reader (subscriptions, liveliness, progress reports); ``recorder`` writes the MCAP
log; ``bridge`` feeds the rerun viewer live.
"""

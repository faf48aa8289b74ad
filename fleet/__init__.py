"""Searchfleet's shared floor: config, maps, grid geometry, wire protocol, key space, bus, and the
fleet-wide tools (launcher, recorder, replay, CLI). ``controller`` and ``simserver`` build on it and
``fleet`` never imports them: it reaches them as processes.
"""

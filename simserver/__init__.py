"""The simulated world of a fleet run: a Stage-like 2D simulator.

Paper section 5; ``docs/architecture.md``, "The simulator".

Pure cores, no network, no clock:

- :mod:`simserver.params` -- Stage's defaults for the Pioneer-3DX, the SICK LMS-200, the fiducial finder,
  and the target's behaviours;
- :mod:`simserver.geometry` -- exact footprints against the native map, each other and beams, and
  collision-safe motion (compiled with numba);
- :mod:`simserver.sensors` -- laser scans and fiducial detections of every robot in one ray pass;
- :mod:`simserver.target` -- the paper's wandering intruder, the evader, scripted waypoints;
- :mod:`simserver.world` -- :class:`~simserver.world.World`: ``sense()`` / ``step(commands)`` / ``truth()``;
- :mod:`simserver.bench` -- simulated seconds per wall second of the core alone.

``simserver/node.py`` is the process around them (zenoh, lockstep and real time), with
:mod:`simserver.build` (the world of a config), :mod:`simserver.starts` (the target's fair start) and
:mod:`simserver.stall` (the wall-clock side of a lockstep wait); ``python -m simserver`` runs it.
"""

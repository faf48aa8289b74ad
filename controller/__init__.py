"""One searcher's brain: the paper's particle filter, map-distance potential field and coordination.

Mottaghi & Vaughan, "An Integrated Particle Filter and Potential Field Method Applied To Cooperative
Multi-Robot Target Tracking" (``../shared/paper/``). The recommended import is::

    from controller.brain import Brain, Detection, Observation, SensorGeometry, Teammate
    from controller.params import BrainParams

    brain = Brain(grid, free, BrainParams(), sensors, rng)  # grid: planning Grid; free: reachable cells
    result = brain.step(observation, teammates)            # once a tick: (v, omega), share, cloud, metrics

Read the modules in the paper's order; each is one step of a tick and is tested alone:

- ``params``: every figure, the paper's and the ones it leaves open, with the reasons for each choice.
- ``motion``: section 2.2.1, the two half-Gaussians around r_t, walls stop particles.
- ``weighting``: section 2.2.2, negative information (footprints) and positive (detections).
- ``resample``: systematic resampling; respawning when the map has been cleared.
- ``fields``: section 3.1 map distance by flood fill; section 3.2's direction walk.
- ``forces``: eq. 5 (one robot), eqs. 6 to 8 (a team; eq. 7 normalised), section 6.2 inertia.
- ``vfh``: the local planner, VFH+ as Player's ``vfh`` driver.
- ``metrics``: entropy of the cloud, coverage.
- ``brain``: the tick that strings them together, and the node-facing dataclasses.
- ``warmup``: one real step on a tiny world, so that a process compiles before its first tick.
- ``bench``: ``python -m controller.bench``, the step's timing.

Where a step is a loop over particles, cells or beams that numpy would run as many array passes, the
loop is compiled with numba and lives beside the step in its module (each module's docstring says
which). ``node.py`` (the process: zenoh in, brain, zenoh out) is the only module that does I/O.
Everything else is pure: numpy arrays in and out, every random draw from the
``numpy.random.Generator`` passed in.
"""

"""Fleet-wide tools: launcher, recorder, MCAP, replay, viewer bridge, experiments, the fleet CLI.

Every tool process (the recorder, the viewer taps, a pool) imports this package first: it reads an
identity the launcher handed it over a pipe before anything else runs (:func:`fleet.security.claim_handed`).
"""

from fleet.security import claim_handed

claim_handed()

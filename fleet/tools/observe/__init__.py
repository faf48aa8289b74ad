"""What a run's wire messages mean to a person: pure functions, no I/O library.

``events`` turns the simulator's and controllers' messages into the run's events (first sighting,
map cleared, lost robots); ``views`` turns wire messages into the Foxglove view messages the log and the
viewer show; ``metrics`` folds a run's messages into the summary's measures. Every other wing stands on
this one; it imports none of them.
"""

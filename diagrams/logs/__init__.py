"""Recorded logs: the observer stack run on measurements a test bed or a flight recorded.

``orbital-contact run S.yaml --record FILE`` writes the sampled measurements a simulated run's
observer stack read (``recording``) and the run's truth beside it (``truth``);
``orbital-contact estimate S.yaml --log FILE --out DIR`` runs the scenario's filters, observers,
estimates, detector and isolator on a log (``estimate``, ``diagrams.systems.playback``) and
writes ``run``'s outputs (``outputs``).

- ``channels``: which channels a scenario reads, with their components, units and rates;
- ``csv_format``: CSV logs (a time column ``t [s]`` and ``<channel>.<component> [<unit>]``);
- ``mcap_format``: MCAP logs of ROS 2 messages (the ``[logs]`` extra: mcap, mcap-ros2-support);
- ``policies``: what is done with jitter, drops, rates, gaps, out-of-order or duplicate stamps
  and NaN (resample, hold and flag, or refuse naming the channel and the time);
- ``config``: the scenario's optional ``recorded_log`` node (MCAP topics, the policies' limits);
- ``perturb``: a clean log made messy on purpose (tests, notebook, benchmarks).
"""

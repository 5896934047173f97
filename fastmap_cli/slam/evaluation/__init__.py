"""How good a SLAM result is: the scores a job's ``outputs`` write into metrics.json.

``metrics`` (trajectory errors and map scores against the truth), ``consistency`` (scan
consistency and loop closure of a laser trajectory), ``sim_facts`` (the simulator's facts about
a run). They import only the layers below (``sharedmap``, ``course``); the benches that run
jobs to measure them are in ``benches``.
"""

"""Benchmarks: the planner table, the environments, the city maps and the paper's timing study
(``uav-dispatch bench``)."""

"""Reproducing the paper: sweeps of runs, Table 1 and the learning-curve figures."""

"""Path planning on a grid map: the GA family (conventional GA, improved GA, GAM, TSP-GAM),
exact reference planners, the paper's flow rule, metrics, tables and figures.

Reads `pierpath.ground.gridmap.GridMap`; never imports `cfd`.
"""

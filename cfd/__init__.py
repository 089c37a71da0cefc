"""The CFD stage: pier geometry, gmsh meshes, flow solvers and readers, resampling to a gridmap.

Every flow source writes the same canonical artifact (`cfd.artifact`); `cfd.resample` turns it
into the planning grid (`pierpath.ground.gridmap.GridMap`). This package never imports `planning`.
"""

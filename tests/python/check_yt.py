"""Open a 3D nebula HDF5 snapshot with yt (its SWIFT frontend), read the gas density and
draw a density slice through z = centre.

Usage: python3 tests/python/check_yt.py SNAPSHOT.hdf5 OUT.png

2D snapshots are not read yet (yt's particle index fails on them), and yt 4.4 fails on any
SWIFT-layout file under numpy >= 2.3 (it converts length-1 attributes with float()).
"""
import sys

import numpy as np
import yt

ds = yt.load(sys.argv[1])
assert type(ds).__name__ == "SwiftDataset", type(ds).__name__
ad = ds.all_data()
rho = ad["gas", "density"]
n = int(np.ravel(ds.parameters["header"]["NumPart_ThisFile"])[0])
assert rho.size == n and np.all(np.isfinite(rho)), (rho.size, n)
yt.SlicePlot(ds, "z", ("gas", "density")).save(sys.argv[2])
print(f"yt: {sys.argv[1]}: {n} gas particles in the box {ds.domain_right_edge}, slice {sys.argv[2]}")

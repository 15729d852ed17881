"""Open a nebula HDF5 snapshot (2D or 3D) with yt (its SWIFT frontend), read the gas density
and draw a density slice through the middle of the box.

Usage: python3 tests/python/check_yt.py SNAPSHOT.hdf5 OUT.png

yt's SWIFT frontend gives a 2D dataset a periodicity of two entries, and its particle index
needs three (IndexError in ParticleBitmap): the script pads it, as a user of yt would. yt 4.4
fails on any SWIFT-layout file under numpy >= 2.3 (it converts length-1 attributes with
float()).
"""
import sys

import numpy as np
import yt

ds = yt.load(sys.argv[1])
assert type(ds).__name__ == "SwiftDataset", type(ds).__name__
periodicity = list(ds.periodicity)
ds._periodicity = tuple(periodicity + [False] * (3 - len(periodicity)))
ad = ds.all_data()
rho = ad["gas", "density"]
n = int(np.ravel(ds.parameters["header"]["NumPart_ThisFile"])[0])
assert rho.size == n and np.all(np.isfinite(rho)), (rho.size, n)
centre = 0.5 * (ds.domain_left_edge + ds.domain_right_edge)
if ds.dimensionality == 2:
    centre[2] = 0.0
yt.SlicePlot(ds, "z", ("gas", "density"), center=centre).save(sys.argv[2])
print(f"yt: {sys.argv[1]}: {ds.dimensionality}D, {n} gas particles in the box "
      f"{ds.domain_right_edge}, slice {sys.argv[2]}")

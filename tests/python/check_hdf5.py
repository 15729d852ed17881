"""Open a nebula HDF5 snapshot with h5py and swiftsimio and read every field (the gravity
fields and the point masses too, when the snapshot has them).

Usage: python3 tests/python/check_hdf5.py SNAPSHOT.hdf5 [SNAPSHOT.csv]

With the CSV snapshot of the same output, the values are compared too. Exits 0 when every
check passes; prints what it read. Needs h5py (and swiftsimio for the second half).
"""
import csv
import sys

import h5py
import numpy as np

FIELDS = ["Coordinates", "Velocities", "Masses", "Densities", "InternalEnergies",
          "SmoothingLengths", "Pressures", "ParticleIDs"]
GRAVITY_FIELDS = ["Potentials", "GravitationalAccelerations"]
BODY_FIELDS = ["Coordinates", "Velocities", "Masses", "ParticleIDs"]
GAMMA_K = {1: 1.732051, 2: 1.778002, 3: 1.825742}


def check_h5py(path):
    with h5py.File(path, "r") as f:
        header = dict(f["Header"].attrs)
        n = int(header["NumPart_ThisFile"][0])
        dim = int(np.ravel(header["Dimension"])[0])
        print(f"h5py: {path}: t = {np.ravel(header['Time'])[0]}, D = {dim}, N = {n}, "
              f"BoxSize = {list(header['BoxSize'])}")
        data = {}
        gravity = [g for g in GRAVITY_FIELDS if g in f["PartType0"]]
        assert len(gravity) in (0, 2), gravity
        for name in FIELDS + gravity:
            ds = f["PartType0"][name]
            values = ds[()]
            assert values.shape[0] == n, (name, values.shape)
            assert np.all(np.isfinite(values)), name
            data[name] = values
            if name == "SmoothingLengths":
                data["gamma_K"] = float(np.ravel(ds.attrs["Kernel support in units of this quantity"])[0])
            print(f"  {name}: shape {values.shape}, dtype {values.dtype}, "
                  f"min {values.min():.6g}, max {values.max():.6g}")
        assert data["Coordinates"].shape == (n, 3)
        if gravity:
            assert data["GravitationalAccelerations"].shape == (n, 3)
        bodies = int(header["NumPart_ThisFile"][3])
        if bodies:
            for name in BODY_FIELDS:
                values = f["PartType3"][name][()]
                assert values.shape[0] == bodies and np.all(np.isfinite(values)), name
            print(f"  PartType3: {bodies} point masses, masses {f['PartType3']['Masses'][()]}")
        assert len(set(data["ParticleIDs"].tolist())) == n
        for group in ["Units", "Cosmology", "Parameters", "HydroScheme"]:
            assert group in f, group
        print(f"  Parameters: {len(f['Parameters'].attrs)} settings")
        box, shift = np.asarray(header["BoxSize"]), np.asarray(header["Shift"])
        inside = (data["Coordinates"] >= 0) & (data["Coordinates"] < box)
        assert inside[:, :dim].all(), "a particle lies outside [0, BoxSize)"
        print(f"  every particle inside [0, BoxSize), Shift = {list(shift)}")
        data["Shift"] = shift
        return data, dim


def check_against_csv(data, dim, csv_path):
    rows = list(csv.DictReader(open(csv_path)))
    rows.sort(key=lambda r: int(r["id"]))
    order = np.argsort(data["ParticleIDs"])
    axes = "xyz"[:dim]
    for k, a in enumerate(axes):
        x = np.array([float(r[a]) for r in rows])
        # Coordinates are the run's positions plus Header/Shift.
        assert np.allclose(x + data["Shift"][k], data["Coordinates"][order, k],
                           rtol=0, atol=1e-12 * max(1.0, np.abs(x).max())), a
    rho = np.array([float(r["rho"]) for r in rows])
    assert np.array_equal(rho, data["Densities"][order])
    h = np.array([float(r["h"]) for r in rows])
    # SmoothingLengths follow SWIFT: kernel support = gamma_K * SmoothingLengths = 2 h, with
    # the cubic spline's gamma_K (sqrt(3), 1.778002, sqrt(10/3)) written beside them.
    assert abs(data["gamma_K"] / GAMMA_K[dim] - 1) < 1e-6, data["gamma_K"]
    assert np.allclose(data["SmoothingLengths"][order] * data["gamma_K"], 2.0 * h, rtol=1e-12)
    print(f"  matches {csv_path} (positions, densities, smoothing lengths)")


def check_swiftsimio(path, n):
    import swiftsimio as sw

    d = sw.load(path)
    gas = d.gas
    for name in ["coordinates", "velocities", "masses", "densities", "internal_energies",
                 "smoothing_lengths", "pressures", "particle_ids"]:
        values = getattr(gas, name)
        assert len(values) == n, name
    names = ["gas particles"]
    try:
        potentials = gas.potentials
        assert len(potentials) == n
        names.append("potentials")
    except AttributeError:
        pass
    box = np.asarray(d.metadata.boxsize)
    x = np.asarray(gas.coordinates)
    dim = int(d.metadata.dimension[0]) if np.ndim(d.metadata.dimension) else int(d.metadata.dimension)
    assert ((x[:, :dim] >= 0) & (x[:, :dim] < box[:dim])).all(), "swiftsimio: outside the box"
    # Units: a scenario without units is dimensionless, one with units carries them.
    with h5py.File(path, "r") as f:
        system = f["Parameters"].attrs["InternalUnitSystem:name"]
        system = system.decode() if isinstance(system, bytes) else str(system)
        unit_length = float(np.ravel(f["Units"].attrs["Unit length in cgs (U_L)"])[0])
        unit_mass = float(np.ravel(f["Units"].attrs["Unit mass in cgs (U_M)"])[0])
    rho = gas.densities
    if system.startswith("dimensionless"):
        assert rho.units.is_dimensionless, rho.units
    else:
        cgs = float(rho[0].to("g/cm**3").value)
        expect = float(np.asarray(rho[0].value)) * unit_mass / unit_length**3
        # swiftsimio maps the unit values onto named units (Msun, kpc) of its own.
        assert abs(cgs / expect - 1) < 1e-4, (cgs, expect)
    print(f"swiftsimio: read {n} {', '.join(names)}, every field, all inside the box "
          f"{d.metadata.boxsize}; units {system}: densities in {rho.units}")


def main():
    path = sys.argv[1]
    data, dim = check_h5py(path)
    if len(sys.argv) > 2:
        check_against_csv(data, dim, sys.argv[2])
    try:
        import swiftsimio  # noqa: F401
    except ImportError:
        print("swiftsimio not installed: skipped")
        return
    check_swiftsimio(path, len(data["Masses"]))


if __name__ == "__main__":
    main()

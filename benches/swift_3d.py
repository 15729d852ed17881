#!/usr/bin/env python3
"""nebula and SWIFT side by side in 3D, on the same particles, scored the same way.

  ics SNAPSHOT OUT      nebula's t = 0 HDF5 snapshot as a SWIFT initial-conditions file
  sod SNAPSHOT          L1 of rho, v_x, p, u on 0.5 <= x < 1.5 against the exact Riemann
                        solution of Sod's states at x0 = 1 (gamma 5/3), at the snapshot's time
  sedov SNAPSHOT        the peak of the density binned in shells 0.005 wide about the box
                        centre, against the similarity radius 1.15167 (E t^2 / rho)^(1/5)
                        (E = 1, rho = 1, gamma 5/3)

A snapshot is nebula's or SWIFT's: both write `PartType0` with `Coordinates`, `Velocities`,
`Densities`, `Pressures` and `InternalEnergies`. Needs h5py and numpy (Debian: python3-h5py).
"""

import math
import sys

import h5py
import numpy as np

GAMMA = 5 / 3
SOD_LEFT, SOD_RIGHT, SOD_X0, SOD_INTERVAL = (1.0, 0.0, 1.0), (0.125, 0.0, 0.1), 1.0, (0.5, 1.5)


def ics(snapshot, out):
    with h5py.File(snapshot, "r") as f, h5py.File(out, "w") as g:
        gas = f["PartType0"]
        n = gas["Masses"].shape[0]
        header = g.create_group("Header")
        header.attrs["BoxSize"] = f["Header"].attrs["BoxSize"]
        header.attrs["NumPart_Total"] = [n, 0, 0, 0, 0, 0]
        header.attrs["NumPart_Total_HighWord"] = [0] * 6
        header.attrs["NumPart_ThisFile"] = [n, 0, 0, 0, 0, 0]
        header.attrs["Time"] = 0.0
        header.attrs["NumFilesPerSnapshot"] = 1
        header.attrs["MassTable"] = [0.0] * 6
        header.attrs["Flag_Entropy_ICs"] = 0
        header.attrs["Dimension"] = 3
        units = g.create_group("Units")
        for name in ["U_L", "U_M", "U_t", "U_I", "U_T"]:
            quantity = {"U_L": "length", "U_M": "mass", "U_t": "time", "U_I": "current", "U_T": "temperature"}
            units.attrs[f"Unit {quantity[name]} in cgs ({name})"] = 1.0
        part = g.create_group("PartType0")
        part.create_dataset("Coordinates", data=gas["Coordinates"][:], dtype="d")
        part.create_dataset("Velocities", data=gas["Velocities"][:], dtype="f")
        part.create_dataset("Masses", data=gas["Masses"][:], dtype="f")
        part.create_dataset("SmoothingLength", data=gas["SmoothingLengths"][:], dtype="f")
        part.create_dataset("InternalEnergy", data=gas["InternalEnergies"][:], dtype="f")
        part.create_dataset("ParticleIDs", data=gas["ParticleIDs"][:], dtype="L")
    print(f"{out}: {n} particles")


def pressure_function(p, rho, pk):
    """Toro's f_K(p) and its derivative for one side of the Riemann problem."""
    c = math.sqrt(GAMMA * pk / rho)
    if p > pk:
        a, b = 2 / ((GAMMA + 1) * rho), (GAMMA - 1) / (GAMMA + 1) * pk
        q = math.sqrt(a / (p + b))
        return (p - pk) * q, q * (1 - 0.5 * (p - pk) / (p + b))
    e = (GAMMA - 1) / (2 * GAMMA)
    return 2 * c / (GAMMA - 1) * ((p / pk) ** e - 1), (p / pk) ** (-(GAMMA + 1) / (2 * GAMMA)) / (rho * c)


def riemann(left, right, s):
    """The exact solution (rho, v, p) at similarity coordinate s = (x - x0) / t (Toro, ch. 4)."""
    (rl, vl, pl), (rr, vr, pr) = left, right
    p = 0.5 * (pl + pr)
    for _ in range(100):
        fl, dl = pressure_function(p, rl, pl)
        fr, dr = pressure_function(p, rr, pr)
        step = (fl + fr + vr - vl) / (dl + dr)
        p = max(p - step, 1e-12)
        if abs(step) < 1e-14 * p:
            break
    v = 0.5 * (vl + vr) + 0.5 * (pressure_function(p, rr, pr)[0] - pressure_function(p, rl, pl)[0])
    g1, g2 = (GAMMA - 1) / (GAMMA + 1), (GAMMA - 1) / (2 * GAMMA)
    if s < v:
        rho_k, v_k, p_k, sign = rl, vl, pl, -1
    else:
        rho_k, v_k, p_k, sign = rr, vr, pr, 1
    c_k = math.sqrt(GAMMA * p_k / rho_k)
    if p > p_k:
        speed = v_k + sign * c_k * math.sqrt((GAMMA + 1) / (2 * GAMMA) * p / p_k + g2)
        if sign * (s - speed) > 0:
            return rho_k, v_k, p_k
        return rho_k * (p / p_k + g1) / (g1 * p / p_k + 1), v, p
    head = v_k + sign * c_k
    tail = v + sign * c_k * (p / p_k) ** g2
    if sign * (s - head) > 0:
        return rho_k, v_k, p_k
    if sign * (s - tail) < 0:
        return rho_k * (p / p_k) ** (1 / GAMMA), v, p
    w = 2 / (GAMMA + 1) - sign * (GAMMA - 1) / ((GAMMA + 1) * c_k) * (v_k - s)
    return rho_k * w ** (2 / (GAMMA - 1)), 2 / (GAMMA + 1) * (-sign * c_k + (GAMMA - 1) / 2 * v_k + s), p_k * w ** (2 * GAMMA / (GAMMA - 1))


def read(snapshot):
    with h5py.File(snapshot, "r") as f:
        gas = f["PartType0"]
        fields = {k: gas[k][:].astype(float) for k in ["Coordinates", "Velocities", "Densities", "Pressures", "InternalEnergies"]}
        return float(np.ravel(f["Header"].attrs["Time"])[0]), fields


def sod(snapshot):
    t, gas = read(snapshot)
    x = gas["Coordinates"][:, 0]
    inside = (x >= SOD_INTERVAL[0]) & (x < SOD_INTERVAL[1])
    exact = np.array([riemann(SOD_LEFT, SOD_RIGHT, (xi - SOD_X0) / t) for xi in x[inside]])
    rho, v, p = exact.T
    u = p / ((GAMMA - 1) * rho)
    got = [gas["Densities"][inside], gas["Velocities"][inside, 0], gas["Pressures"][inside], gas["InternalEnergies"][inside]]
    l1 = [np.mean(np.abs(a - b)) for a, b in zip(got, [rho, v, p, u])]
    print(f"{snapshot}: t = {t:.4f}, {inside.sum()} particles, L1 rho {l1[0]:.4e} v {l1[1]:.4e} p {l1[2]:.4e} u {l1[3]:.4e}")


def sedov(snapshot):
    t, gas = read(snapshot)
    r = np.linalg.norm(gas["Coordinates"] - 0.5, axis=1)
    width, bins = 0.005, 100
    k = (r / width).astype(int)
    keep = k < bins
    sums = np.bincount(k[keep], weights=gas["Densities"][keep], minlength=bins)
    counts = np.bincount(k[keep], minlength=bins)
    mean = np.where(counts > 0, sums / np.maximum(counts, 1), 0.0)
    peak = int(np.argmax(mean))
    r_peak, r_exact = (peak + 0.5) * width, 1.15167 * (t * t) ** 0.2
    print(f"{snapshot}: t = {t:.4f}, R_peak {r_peak:.4f} ({100 * (r_peak / r_exact - 1):+.2f}% of {r_exact:.4f}), peak rho {mean[peak]:.2f}")


if __name__ == "__main__":
    commands = {"ics": ics, "sod": sod, "sedov": sedov}
    if len(sys.argv) < 3 or sys.argv[1] not in commands:
        sys.exit(__doc__)
    commands[sys.argv[1]](*sys.argv[2:])

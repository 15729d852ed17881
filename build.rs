//! Writes the fast multipole method's expansion kernels (`src/gravity/expansion.rs`) out as
//! straight-line code: every multi-index sum of a total order is known at build time, and
//! unrolled it runs several times faster than loops over index tables.

use std::fmt::Write;

/// The total order of the expansions.
const ORDER: usize = 4;

fn indices() -> Vec<[usize; 3]> {
    let mut out = Vec::new();
    for n in 0..=ORDER {
        for a in (0..=n).rev() {
            for b in (0..=n - a).rev() {
                out.push([a, b, n - a - b]);
            }
        }
    }
    out
}

fn order(k: [usize; 3]) -> usize {
    k[0] + k[1] + k[2]
}

struct Table {
    index: Vec<[usize; 3]>,
}

impl Table {
    fn slot(&self, k: [usize; 3]) -> usize {
        self.index
            .iter()
            .position(|&i| i == k)
            .expect("a multi-index of the table")
    }

    /// The axis a multi-index steps down along (its first non-zero one).
    fn axis(k: [usize; 3]) -> usize {
        (0..3).find(|&a| k[a] > 0).expect("not the zero index")
    }

    fn down(k: [usize; 3], axis: usize, by: usize) -> Option<[usize; 3]> {
        let mut d = k;
        d[axis] = d[axis].checked_sub(by)?;
        Some(d)
    }
}

/// `d^n / n!` of every slot.
fn monomials(t: &Table, out: &mut String) {
    writeln!(
        out,
        "#[inline(always)]\npub fn monomials<T: Real>(d: [T; 3]) -> [T; TERMS] {{"
    )
    .unwrap();
    writeln!(out, "    let m0 = T::splat(1.0);").unwrap();
    for (k, &n) in t.index.iter().enumerate().skip(1) {
        let axis = Table::axis(n);
        let below = t.slot(Table::down(n, axis, 1).expect("positive"));
        let scale = 1.0 / n[axis] as f64;
        writeln!(
            out,
            "    let m{k} = m{below} * d[{axis}] * T::splat({scale:?});"
        )
        .unwrap();
    }
    let all: Vec<String> = (0..t.index.len()).map(|k| format!("m{k}")).collect();
    writeln!(out, "    [{}]\n}}\n", all.join(", ")).unwrap();
}

/// `D_n(r)` by the Hermite recursion, `R^(j)` named `r{j}_{slot}`.
fn derivatives(t: &Table, out: &mut String) {
    writeln!(
        out,
        "#[inline(always)]\npub fn derivatives<T: Real>(r: [T; 3]) -> [T; TERMS] {{"
    )
    .unwrap();
    writeln!(
        out,
        "    let inv_r2 = T::splat(1.0) / (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);"
    )
    .unwrap();
    writeln!(out, "    let b0 = inv_r2.sqrt();").unwrap();
    for j in 1..=ORDER {
        let c = -((2 * j - 1) as f64);
        writeln!(out, "    let b{j} = b{} * inv_r2 * T::splat({c:?});", j - 1).unwrap();
    }
    for j in 0..=ORDER {
        writeln!(out, "    let r{j}_0 = b{j};").unwrap();
    }
    for (k, &n) in t.index.iter().enumerate().skip(1) {
        let axis = Table::axis(n);
        let below = t.slot(Table::down(n, axis, 1).expect("positive"));
        let two = Table::down(n, axis, 2).map(|d| t.slot(d));
        for j in 0..=ORDER - order(n) {
            let mut e = format!("r[{axis}] * r{}_{below}", j + 1);
            if let Some(two) = two {
                write!(
                    e,
                    " + T::splat({:?}) * r{}_{two}",
                    (n[axis] - 1) as f64,
                    j + 1
                )
                .unwrap();
            }
            writeln!(out, "    let r{j}_{k} = {e};").unwrap();
        }
    }
    let all: Vec<String> = (0..t.index.len()).map(|k| format!("r0_{k}")).collect();
    writeln!(out, "    [{}]\n}}\n", all.join(", ")).unwrap();
}

/// The M2L terms `(n, m, n + m)`, `|n| + |m| <= ORDER`, without the dipole (`|m| = 1`).
fn m2l_terms(t: &Table, n: [usize; 3]) -> Vec<(usize, usize)> {
    t.index
        .iter()
        .filter(|&&m| order(m) != 1 && order(n) + order(m) <= ORDER)
        .map(|&m| (t.slot(m), t.slot([n[0] + m[0], n[1] + m[1], n[2] + m[2]])))
        .collect()
}

/// The sum of slot `n`'s M2L terms `M_m D_(n+m)`, each with the sign `(-1)^|m|` at the
/// receiving end (`near`).
fn m2l_sum(t: &Table, n: [usize; 3], near: bool) -> String {
    let mut sum = String::new();
    for (i, (m, nm)) in m2l_terms(t, n).into_iter().enumerate() {
        let minus = near && order(t.index[m]) % 2 == 1;
        let term = format!("m[{m}] * d[{nm}]");
        match (i, minus) {
            (0, false) => sum.push_str(&term),
            (0, true) => write!(sum, "-({term})").unwrap(),
            (_, false) => write!(sum, " + {term}").unwrap(),
            (_, true) => write!(sum, " - {term}").unwrap(),
        }
    }
    sum
}

/// The two ends of the symmetric M2L: the receiving end `f += (-1)^|m| M_m D_(n+m)`, the
/// far end `f += (-1)^|n| M_m D_(n+m)`.
fn m2l(t: &Table, out: &mut String) {
    for (name, near) in [("m2l_near", true), ("m2l_far", false)] {
        writeln!(
            out,
            "#[inline(always)]\npub fn {name}<T: Real>(d: &[T; TERMS], m: &[T; TERMS], f: &mut [T; TERMS]) {{"
        )
        .unwrap();
        for (k, &n) in t.index.iter().enumerate() {
            let mut sum = m2l_sum(t, n, near);
            if sum.contains(" + ") || sum.contains(" - ") {
                sum = format!("({sum})");
            }
            let flip = !near && order(n) % 2 == 1;
            let op = if flip { "-" } else { "+" };
            writeln!(out, "    f[{k}] = f[{k}] {op} {sum};").unwrap();
        }
        writeln!(out, "}}\n").unwrap();
    }
}

/// A point mass with a cell, the two ends of the symmetric M2L when one end is a point (a
/// cell of radius 0, its multipole the mass alone): `point_field` the point's local
/// expansion to first order (`f[0]` the potential's, `f[1..4]` the force's slots), the same
/// sums as `m2l_near`'s first slots; `point_reaction` the cell's `f = (-1)^|n| m D_n`, the
/// only term of `m2l_far` that a point's multipole leaves.
fn point_m2l(t: &Table, out: &mut String) {
    writeln!(
        out,
        "#[inline(always)]\npub fn point_field<T: Real>(d: &[T; TERMS], m: &[T; TERMS]) -> [T; 4] {{"
    )
    .unwrap();
    let mut slots = Vec::new();
    for (k, &n) in t
        .index
        .iter()
        .enumerate()
        .take_while(|(_, n)| order(**n) <= 1)
    {
        writeln!(out, "    let f{k} = {};", m2l_sum(t, n, true)).unwrap();
        slots.push(format!("f{k}"));
    }
    writeln!(out, "    [{}]\n}}\n", slots.join(", ")).unwrap();
    writeln!(
        out,
        "#[inline(always)]\npub fn point_reaction<T: Real>(d: &[T; TERMS], m: T) -> [T; TERMS] {{"
    )
    .unwrap();
    let terms: Vec<String> = t
        .index
        .iter()
        .enumerate()
        .map(|(k, &n)| {
            let sign = if order(n) % 2 == 1 { "-" } else { "" };
            format!("{sign}(m * d[{k}])")
        })
        .collect();
    writeln!(out, "    [{}]\n}}\n", terms.join(", ")).unwrap();
}

/// `M'_n += sum_{k <= n} M_k t^(n-k)/(n-k)!` and `F'_k += sum_{n >= k} F_n t^(n-k)/(n-k)!`.
fn shifts(t: &Table, out: &mut String) {
    let pairs: Vec<(usize, usize, usize)> = t
        .index
        .iter()
        .enumerate()
        .flat_map(|(n, &nn)| {
            t.index
                .iter()
                .enumerate()
                .filter(move |(_, kk)| (0..3).all(|a| kk[a] <= nn[a]))
                .map(move |(k, &kk)| (n, k, [nn[0] - kk[0], nn[1] - kk[1], nn[2] - kk[2]]))
        })
        .map(|(n, k, d)| (n, k, t.slot(d)))
        .collect();
    // Each output slot sums its pairs' terms: M2M by `n` from the child's `c[k]`, L2L by `k`
    // from the parent's `f[n]`.
    let sums = [("shift_multipole", "c", true), ("shift_local", "f", false)];
    for (name, input, by_n) in sums {
        writeln!(
            out,
            "#[inline(always)]\npub fn {name}(out: &mut Coefficients, {input}: &Coefficients, t: &Coefficients) {{"
        )
        .unwrap();
        for slot in 0..t.index.len() {
            let terms: Vec<String> = pairs
                .iter()
                .filter(|p| if by_n { p.0 == slot } else { p.1 == slot })
                .map(|&(n, k, d)| format!("{input}[{}] * t[{d}]", if by_n { k } else { n }))
                .collect();
            writeln!(out, "    out[{slot}] += {};", terms.join(" + ")).unwrap();
        }
        writeln!(out, "}}\n").unwrap();
    }
}

/// `(a / G, phi / G)` from a local expansion and the monomials of `s`.
fn evaluate(t: &Table, out: &mut String) {
    writeln!(
        out,
        "#[inline(always)]\npub fn evaluate_monomials(f: &Coefficients, s: &Coefficients) -> ([f64; 3], f64) {{"
    )
    .unwrap();
    let phi: Vec<String> = (0..t.index.len())
        .map(|k| format!("f[{k}] * s[{k}]"))
        .collect();
    writeln!(out, "    let phi = -({});", phi.join(" + ")).unwrap();
    for axis in 0..3 {
        let terms: Vec<String> = t
            .index
            .iter()
            .enumerate()
            .filter(|(_, n)| order(**n) < ORDER)
            .map(|(k, &n)| {
                let mut up = n;
                up[axis] += 1;
                format!("f[{}] * s[{k}]", t.slot(up))
            })
            .collect();
        writeln!(out, "    let a{axis} = {};", terms.join(" + ")).unwrap();
    }
    writeln!(out, "    ([a0, a1, a2], phi)\n}}").unwrap();
}

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    let t = Table { index: indices() };
    let mut out = String::new();
    writeln!(out, "// Written by build.rs.\n").unwrap();
    writeln!(
        out,
        "/// The total order of the expansions (multipoles and local expansions alike)."
    )
    .unwrap();
    writeln!(out, "pub const ORDER: usize = {ORDER};\n").unwrap();
    writeln!(out, "/// Multi-indices of total order at most [`ORDER`].").unwrap();
    writeln!(out, "pub const TERMS: usize = {};\n", t.index.len()).unwrap();
    writeln!(out, "/// The multi-index of each slot.").unwrap();
    writeln!(
        out,
        "pub const INDEX: [[usize; 3]; TERMS] = {:?};\n",
        t.index
    )
    .unwrap();
    monomials(&t, &mut out);
    derivatives(&t, &mut out);
    m2l(&t, &mut out);
    point_m2l(&t, &mut out);
    shifts(&t, &mut out);
    evaluate(&t, &mut out);
    let dir = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    std::fs::write(std::path::Path::new(&dir).join("expansion_terms.rs"), out)
        .expect("OUT_DIR is writable");
}

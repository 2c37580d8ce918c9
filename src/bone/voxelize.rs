//! Exact, deterministic voxel occupancy of a closed triangle mesh.
//!
//! A voxel with integer key `k = (i, j, l)` spans `[k·h, (k+1)·h)` on each axis (the same
//! convention as parry's `Voxels`: the grid is anchored at the bone-frame origin) and is
//! **filled iff its centre `(k + ½)·h` lies inside the mesh**. Inside is decided by the non-zero
//! winding rule along a vertical ray through each column of voxel centres:
//!
//! 1. every triangle is rasterised onto the lattice of column centres `(x, y)` with the
//!    rasteriser's "top-left" tie rule, so that a column passing exactly through a shared edge or
//!    vertex is counted by exactly one of the triangles meeting there (a watertight mesh gives no
//!    double or missing crossing);
//! 2. each hit records the height `z` of the triangle at the column and `±1` from the sign of
//!    the triangle's projected area (orientation-agnostic: either outward or inward winding works);
//! 3. per column, crossings are sorted by `z` and a voxel centre is inside when the sum of the
//!    crossings strictly below it is non-zero.
//!
//! Everything is computed in f64 from the input coordinates; the result depends only on the
//! input (no hashing, no threads), so it is bit-for-bit deterministic. A column whose crossings
//! do not sum to zero means the mesh is not closed, which is reported as an error (holes in
//! vertical faces are invisible to vertical rays and go undetected).

use super::error::BoneError;
use nalgebra::Vector3;

/// Dense occupancy of a voxel range: `bits` holds, per column `(ix, iy)` (column index
/// `ix * ny + iy`), `words_per_column` 64-bit words whose bit `l` is voxel `origin.z + l`.
pub(super) struct Occupancy {
    pub origin: [i32; 3],
    pub dims: [usize; 3],
    pub words_per_column: usize,
    pub bits: Vec<u64>,
}

/// Largest number of voxels a bone may have (keeps the dense side structure and parry's chunks
/// within a few hundred MiB).
pub(super) const MAX_VOXELS: f64 = 2.0e8;

/// `floor(t)`, except that values within 1e-9 of an integer snap to it (so that a box face at
/// exactly a multiple of `h` does not gain an empty layer through round-off).
fn snap_floor(t: f64) -> f64 {
    let r = t.round();
    if (t - r).abs() < 1e-9 {
        r
    } else {
        t.floor()
    }
}

fn snap_ceil(t: f64) -> f64 {
    let r = t.round();
    if (t - r).abs() < 1e-9 {
        r
    } else {
        t.ceil()
    }
}

/// Is the directed (counter-clockwise) edge `a → b` a "top-left" edge, i.e. does it own the
/// points lying exactly on it? Exactly one of `a → b` and `b → a` does.
fn owns_edge(a: [f64; 2], b: [f64; 2]) -> bool {
    let dy = b[1] - a[1];
    let dx = b[0] - a[0];
    dy < 0.0 || (dy == 0.0 && dx < 0.0)
}

/// Edge function: twice the signed area of `(a, b, p)`; positive when `p` is left of `a → b`.
fn edge(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Voxelizes a closed triangle mesh (see the module documentation for the criterion).
pub(super) fn occupancy(
    vertices: &[Vector3<f64>],
    indices: &[[u32; 3]],
    h: f64,
) -> Result<Occupancy, BoneError> {
    if vertices.is_empty() || indices.is_empty() {
        return Err(BoneError::InvalidMesh("the mesh has no triangles".into()));
    }
    if let Some(i) = vertices
        .iter()
        .position(|v| !(v.x.is_finite() && v.y.is_finite() && v.z.is_finite()))
    {
        return Err(BoneError::InvalidMesh(format!("vertex {i} is not finite")));
    }
    if let Some(t) = indices
        .iter()
        .position(|t| t.iter().any(|&i| i as usize >= vertices.len()))
    {
        return Err(BoneError::InvalidMesh(format!(
            "triangle {t} indexes a vertex beyond the {} vertices",
            vertices.len()
        )));
    }

    let mut lo = vertices[0];
    let mut hi = vertices[0];
    for v in vertices {
        lo = lo.inf(v);
        hi = hi.sup(v);
    }
    let mut origin = [0i32; 3];
    let mut dims = [0usize; 3];
    for a in 0..3 {
        let k0 = snap_floor(lo[a] / h);
        let k1 = snap_ceil(hi[a] / h).max(k0 + 1.0);
        if k0 < i32::MIN as f64 / 2.0 || k1 > i32::MAX as f64 / 2.0 {
            return Err(BoneError::InvalidMesh(
                "the mesh is too large for 32-bit voxel keys".into(),
            ));
        }
        origin[a] = k0 as i32;
        dims[a] = (k1 - k0) as usize;
    }
    let total = dims[0] as f64 * dims[1] as f64 * dims[2] as f64;
    if total > MAX_VOXELS {
        return Err(BoneError::InvalidMesh(format!(
            "the mesh's bounding box holds {total:.3e} voxels (limit {MAX_VOXELS:.0e})"
        )));
    }

    let [nx, ny, nz] = dims;
    let centre = |axis: usize, i: usize| (origin[axis] as f64 + i as f64 + 0.5) * h;

    // 1–2: crossings (column, z, ±1).
    let mut crossings: Vec<(u32, f64, i32)> = Vec::new();
    for tri in indices {
        let p = tri.map(|i| vertices[i as usize]);
        let mut a = [p[0].x, p[0].y];
        let mut b = [p[1].x, p[1].y];
        let c = [p[2].x, p[2].y];
        let (mut za, mut zb, zc) = (p[0].z, p[1].z, p[2].z);
        let area = edge(a, b, c);
        if area == 0.0 {
            continue; // vertical triangle: no vertical ray crosses its interior
        }
        let delta = if area > 0.0 { -1 } else { 1 };
        if area < 0.0 {
            std::mem::swap(&mut a, &mut b);
            std::mem::swap(&mut za, &mut zb);
        }
        let area = area.abs();
        let own_bc = owns_edge(b, c);
        let own_ca = owns_edge(c, a);
        let own_ab = owns_edge(a, b);

        let minx = a[0].min(b[0]).min(c[0]);
        let maxx = a[0].max(b[0]).max(c[0]);
        let miny = a[1].min(b[1]).min(c[1]);
        let maxy = a[1].max(b[1]).max(c[1]);
        // Column centres within the bounding box (padded by one, tested exactly below).
        let range = |axis: usize, lo: f64, hi: f64, n: usize| {
            let i0 = ((lo / h - 0.5).floor() - origin[axis] as f64 - 1.0).max(0.0);
            let i1 = ((hi / h - 0.5).ceil() - origin[axis] as f64 + 1.0).min(n as f64 - 1.0);
            (i0 <= i1).then_some((i0 as usize, i1 as usize))
        };
        let (Some((ix0, ix1)), Some((iy0, iy1))) =
            (range(0, minx, maxx, nx), range(1, miny, maxy, ny))
        else {
            continue;
        };
        for ix in ix0..=ix1 {
            let x = centre(0, ix);
            for iy in iy0..=iy1 {
                let q = [x, centre(1, iy)];
                let wa = edge(b, c, q);
                let wb = edge(c, a, q);
                let wc = edge(a, b, q);
                let inside = |w: f64, own: bool| w > 0.0 || (w == 0.0 && own);
                if inside(wa, own_bc) && inside(wb, own_ca) && inside(wc, own_ab) {
                    let z = (wa * za + wb * zb + wc * zc) / area;
                    crossings.push(((ix * ny + iy) as u32, z, delta));
                }
            }
        }
    }
    crossings.sort_unstable_by(|p, q| p.0.cmp(&q.0).then(p.1.total_cmp(&q.1)));

    // 3: fill each column by the non-zero winding rule.
    let words_per_column = nz.div_ceil(64);
    let mut bits = vec![0u64; nx * ny * words_per_column];
    let mut s = 0;
    while s < crossings.len() {
        let col = crossings[s].0;
        let mut e = s;
        while e < crossings.len() && crossings[e].0 == col {
            e += 1;
        }
        let column = &crossings[s..e];
        if column.iter().map(|c| c.2).sum::<i32>() != 0 {
            let (ix, iy) = (col as usize / ny, col as usize % ny);
            return Err(BoneError::InvalidMesh(format!(
                "the mesh is not closed: the vertical line x = {:.6} m, y = {:.6} m crosses it \
                 with a non-zero total winding",
                centre(0, ix),
                centre(1, iy)
            )));
        }
        let words = &mut bits[col as usize * words_per_column..][..words_per_column];
        let mut winding = 0;
        let mut next = 0;
        for l in 0..nz {
            let z = centre(2, l);
            while next < column.len() && column[next].1 < z {
                winding += column[next].2;
                next += 1;
            }
            if winding != 0 {
                words[l / 64] |= 1u64 << (l % 64);
            }
        }
        s = e;
    }

    Ok(Occupancy {
        origin,
        dims,
        words_per_column,
        bits,
    })
}

/// The closed, outward-oriented triangle mesh of the axis-aligned box `[lo, hi]`.
pub(super) fn box_mesh(lo: Vector3<f64>, hi: Vector3<f64>) -> (Vec<Vector3<f64>>, Vec<[u32; 3]>) {
    let v = |i: u32| {
        Vector3::new(
            if i & 1 == 0 { lo.x } else { hi.x },
            if i & 2 == 0 { lo.y } else { hi.y },
            if i & 4 == 0 { lo.z } else { hi.z },
        )
    };
    let vertices = (0..8).map(v).collect();
    // Corner index bits: 1 = +x, 2 = +y, 4 = +z. Faces wound counter-clockwise seen from outside.
    let indices = vec![
        [0, 2, 3],
        [0, 3, 1], // -z
        [4, 5, 7],
        [4, 7, 6], // +z
        [0, 1, 5],
        [0, 5, 4], // -y
        [2, 6, 7],
        [2, 7, 3], // +y
        [0, 4, 6],
        [0, 6, 2], // -x
        [1, 3, 7],
        [1, 7, 5], // +x
    ];
    (vertices, indices)
}

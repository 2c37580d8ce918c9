//! Binary STL, written and read by hand.
//!
//! No crate: a binary STL is an 80-byte header, a little-endian `u32` triangle count and one
//! fixed 50-byte record per triangle (normal and three vertices as 12 `f32`, then a `u16`
//! attribute), so the writer is a few lines and its output is byte-for-byte under our control,
//! which the committed-files test relies on.

use super::files::ModelError;

/// A triangle: three vertices (metres), counter-clockwise seen from outside the solid.
pub type Triangle = [[f64; 3]; 3];

/// The header every generated STL carries. It must not begin with `solid`, which readers take
/// for the ASCII format.
const HEADER: &[u8] = b"surgbench binary STL, metres; generated, do not edit";

/// Bytes of one triangle record.
const RECORD: usize = 50;

/// Encodes `triangles` as a binary STL (normals from the vertex order, right-hand rule).
pub fn write_binary_stl(triangles: &[Triangle]) -> Vec<u8> {
    let mut out = Vec::with_capacity(84 + RECORD * triangles.len());
    let mut header = [b' '; 80];
    header[..HEADER.len()].copy_from_slice(HEADER);
    out.extend_from_slice(&header);
    out.extend_from_slice(&(triangles.len() as u32).to_le_bytes());
    for t in triangles {
        let n = normal(t);
        for v in std::iter::once(&n).chain(t.iter()) {
            for c in v {
                out.extend_from_slice(&(*c as f32).to_le_bytes());
            }
        }
        out.extend_from_slice(&0u16.to_le_bytes());
    }
    out
}

/// Unit normal of a triangle by the right-hand rule (zero for a degenerate triangle).
fn normal(t: &Triangle) -> [f64; 3] {
    let u = [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]];
    let v = [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]];
    let n = [
        u[1] * v[2] - u[2] * v[1],
        u[2] * v[0] - u[0] * v[2],
        u[0] * v[1] - u[1] * v[0],
    ];
    let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if len > 0.0 {
        [n[0] / len, n[1] / len, n[2] / len]
    } else {
        [0.0; 3]
    }
}

/// Why `tris` is not a closed, consistently oriented surface (`None` when it is): welded at
/// their exact vertex coordinates, every directed edge must appear once and its reverse once.
/// An edge shared by two solids' coincident faces appears twice in one direction.
pub fn open_edge(tris: &[Triangle]) -> Option<String> {
    let from_bits = |k: &[u64; 3]| k.map(f64::from_bits);
    let key = |v: [f64; 3]| v.map(f64::to_bits);
    let mut edges: std::collections::BTreeMap<([u64; 3], [u64; 3]), usize> =
        std::collections::BTreeMap::new();
    for t in tris {
        for k in 0..3 {
            *edges.entry((key(t[k]), key(t[(k + 1) % 3]))).or_default() += 1;
        }
    }
    edges.iter().find_map(|((a, b), n)| {
        if *n != 1 {
            Some(format!(
                "edge {:?}→{:?} used {n} times",
                from_bits(a),
                from_bits(b)
            ))
        } else if edges.get(&(*b, *a)) != Some(&1) {
            Some(format!(
                "edge {:?}→{:?} has no twin",
                from_bits(a),
                from_bits(b)
            ))
        } else {
            None
        }
    })
}

/// Decodes a binary STL into its triangles (vertices widened to `f64`; the stored normals are
/// ignored). `file` names the source in errors.
pub fn read_binary_stl(bytes: &[u8], file: &str) -> Result<Vec<Triangle>, ModelError> {
    let err = |message: String| ModelError::Stl {
        file: file.to_string(),
        message,
    };
    if bytes.len() < 84 {
        return Err(err(format!(
            "{} bytes: shorter than the 84-byte binary header",
            bytes.len()
        )));
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as usize;
    let expected = 84 + RECORD * n;
    if bytes.len() != expected {
        return Err(err(format!(
            "header announces {n} triangles ({expected} bytes) but the file has {} bytes",
            bytes.len()
        )));
    }
    let f = |at: usize| {
        f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as f64
    };
    Ok((0..n)
        .map(|k| {
            let base = 84 + RECORD * k + 12;
            std::array::from_fn(|v| std::array::from_fn(|c| f(base + 12 * v + 4 * c)))
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_record_size() {
        let t: Vec<Triangle> = vec![
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0.0, 0.0, 0.5], [0.0, 0.25, 0.0], [0.125, 0.0, 0.0]],
        ];
        let bytes = write_binary_stl(&t);
        assert_eq!(bytes.len(), 84 + 2 * 50);
        assert!(!bytes.starts_with(b"solid"));
        // Normal of the first triangle is +z.
        let nz = f32::from_le_bytes([bytes[92], bytes[93], bytes[94], bytes[95]]);
        assert_eq!(nz, 1.0);
        assert_eq!(read_binary_stl(&bytes, "t.stl").unwrap(), t);
        let e = read_binary_stl(&bytes[..100], "t.stl")
            .unwrap_err()
            .to_string();
        assert!(e.contains("t.stl") && e.contains("2 triangles"), "{e}");
    }
}

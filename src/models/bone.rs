//! The bone test block mesh (docs/references.md §4: Sawbones 50 PCF artificial bone).

use super::files::ModelError;
use super::solids::Solid;
use super::stl::write_binary_stl;
use nalgebra::Vector3;
use std::path::Path;

/// The block of the grinding experiment as the bench models it: 40 × 20 × 15 mm (x along the
/// planned path, y lateral, z depth), metres.
pub const SAWBONES_BLOCK_SIZE_M: [f64; 3] = [0.040, 0.020, 0.015];

/// A closed box mesh (12 triangles, outward normals, binary STL in metres) of edge lengths
/// `size_m`: top face at z = 0, the body in −z, origin at the top-face centre.
///
/// # Panics
/// If an edge length is not finite and positive.
pub fn bone_block_stl(size_m: [f64; 3]) -> Vec<u8> {
    assert!(
        size_m.iter().all(|v| v.is_finite() && *v > 0.0),
        "block edges must be finite and positive: {size_m:?}"
    );
    let [x, y, z] = size_m;
    let solid = Solid::aabb(
        Vector3::new(-0.5 * x, -0.5 * y, -z),
        Vector3::new(0.5 * x, 0.5 * y, 0.0),
    );
    write_binary_stl(&solid.triangles())
}

/// Writes [`bone_block_stl`] to `path` atomically.
pub fn write_bone_block(path: &Path, size_m: [f64; 3]) -> Result<(), ModelError> {
    if !size_m.iter().all(|v| v.is_finite() && *v > 0.0) {
        return Err(ModelError::Geometry(format!(
            "bone block: every edge must be a positive length, got {:?} mm",
            size_m.map(|v| v * 1e3)
        )));
    }
    crate::output::write_atomic(path, &bone_block_stl(size_m))
        .map_err(|e| ModelError::Write(e.message))
}

#[cfg(test)]
mod tests {
    use super::super::solids::tests::{assert_closed, mesh_mass_properties};
    use super::super::stl::read_binary_stl;
    use super::*;

    #[test]
    fn block_is_closed_with_its_top_at_zero() {
        let tris = read_binary_stl(&bone_block_stl(SAWBONES_BLOCK_SIZE_M), "block").unwrap();
        assert_eq!(tris.len(), 12);
        assert_closed(&tris);
        let (vol, com, _) = mesh_mass_properties(&tris);
        assert!((vol / (0.040 * 0.020 * 0.015) - 1.0).abs() < 1e-6);
        assert!((com - Vector3::new(0.0, 0.0, -0.0075)).norm() < 1e-9);
        let zmax = tris.iter().flatten().map(|v| v[2]).fold(f64::MIN, f64::max);
        let zmin = tris.iter().flatten().map(|v| v[2]).fold(f64::MAX, f64::min);
        assert_eq!(zmax, 0.0);
        assert!((zmin + 0.015).abs() < 1e-8);
    }
}

//! Why a bone block cannot be built: a bad configuration field or mesh.

/// Errors of the bone model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BoneError {
    /// A configuration field is invalid; `field` names it.
    #[error("invalid bone configuration `{field}`: {reason}")]
    InvalidConfig {
        /// The offending field, e.g. `"voxel_m"` or `"size_m[2]"`.
        field: &'static str,
        /// Why it is invalid.
        reason: String,
    },
    /// The triangle mesh cannot be voxelized.
    #[error("invalid bone mesh: {0}")]
    InvalidMesh(String),
}

impl BoneError {
    /// The configuration field named by an [`BoneError::InvalidConfig`] error.
    pub fn field(&self) -> Option<&'static str> {
        match self {
            BoneError::InvalidConfig { field, .. } => Some(field),
            BoneError::InvalidMesh(_) => None,
        }
    }
}

pub(crate) fn invalid(field: &'static str, reason: impl Into<String>) -> BoneError {
    BoneError::InvalidConfig {
        field,
        reason: reason.into(),
    }
}

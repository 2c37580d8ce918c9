//! What every model file shares: the extension's XML namespace, generated mesh files, and the errors of generating, reading and checking a model.

use std::path::PathBuf;

/// The XML namespace of the bench's URDF extension.
pub const SURGBENCH_NS: &str = "urn:surgbench:urdf:1";

/// A generated mesh file: its path relative to the URDF's folder and its bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MeshFile {
    /// Path relative to the URDF's folder, as written in the URDF (e.g. `meshes/base.stl`).
    pub path: String,
    /// The binary STL bytes.
    pub bytes: Vec<u8>,
}

/// Why a model could not be generated, read or checked. Every variant names the file (or
/// `<string>` when the URDF came from memory) and, where there is one, the element and attribute
/// at fault.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// A file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not well-formed XML.
    #[error("{file}: malformed XML: {message}")]
    Xml {
        /// The file.
        file: String,
        /// The parser's message (with line and column).
        message: String,
    },
    /// An element is wrong as a whole (missing child, duplicate name, unknown type…).
    #[error("{file}: {element}: {message}")]
    Element {
        /// The file.
        file: String,
        /// The element, e.g. `<joint name="slider_1_joint"> (line 40)`.
        element: String,
        /// What is wrong.
        message: String,
    },
    /// An attribute is missing or has a bad value.
    #[error("{file}: {element}: attribute '{attribute}': {message}")]
    Attribute {
        /// The file.
        file: String,
        /// The element.
        element: String,
        /// The attribute.
        attribute: String,
        /// What is wrong.
        message: String,
    },
    /// urdf-rs rejected the file after the bench's own structural checks passed.
    #[error("{file}: urdf-rs cannot read the URDF: {message}")]
    Urdf {
        /// The file.
        file: String,
        /// urdf-rs's message.
        message: String,
    },
    /// A link references a mesh file that does not exist.
    #[error("{file}: link '{link}' references mesh '{mesh}', but {} does not exist", resolved.display())]
    MissingMesh {
        /// The URDF file.
        file: String,
        /// The link whose visual or collision references the mesh.
        link: String,
        /// The filename as written in the URDF.
        mesh: String,
        /// The path it resolves to (against the URDF's folder).
        resolved: PathBuf,
    },
    /// A binary STL file is malformed.
    #[error("{file}: STL: {message}")]
    Stl {
        /// The file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The geometry cannot be modelled (it fails the kinematics' validation).
    #[error("invalid geometry: {0}")]
    Geometry(String),
    /// A file could not be written.
    #[error("{0}")]
    Write(String),
}

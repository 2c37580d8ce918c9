//! SHA-256 of a sweep's inputs, and the build that ran it.

use sha2::{Digest, Sha256};

/// SHA-256 (hex) of `parts`, each length-prefixed so that their boundaries count.
pub fn sha256_hex(parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    for p in parts {
        h.update((p.len() as u64).to_le_bytes());
        h.update(p);
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// The surgbench version.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git commit the binary was built from (`build.rs`; "unknown" outside a git checkout).
pub const COMMIT: &str = env!("SURGBENCH_GIT_COMMIT");

//! Placeholder: replaced by the interruption module (signal handling, cleanup registry).
use std::path::Path;

/// Registration of a temporary path for removal on interruption; dropping unregisters.
pub struct TempGuard;

pub fn register_temp(_path: &Path) -> TempGuard {
    TempGuard
}

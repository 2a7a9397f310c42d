//! The native solver as an engine.

use super::{Engine, PeerOptions};
use crate::error::Result;
use crate::io::{write_file_atomic, ResultSet};
use crate::scene::Scene;
use crate::solver::{self, RunOptions};
use std::path::{Path, PathBuf};

pub struct Native;

impl Engine for Native {
    fn name(&self) -> &'static str {
        "native"
    }
    fn probe_version(
        &self,
        _binary: Option<&Path>,
        _limit: std::time::Duration,
    ) -> Result<Option<String>> {
        Ok(Some(format!("pilestress {}", env!("CARGO_PKG_VERSION"))))
    }
    /// The native "deck" is the scene with every default filled in.
    fn export(&self, scene: &Scene, dir: &Path) -> Result<Vec<PathBuf>> {
        let p = dir.join("scene.toml");
        write_file_atomic(&p, scene.to_toml().as_bytes())?;
        Ok(vec![p])
    }
    fn run(&self, scene: &Scene, opts: &PeerOptions) -> Result<ResultSet> {
        solver::run(
            scene,
            &RunOptions {
                allow_unstable: false,
                progress: false,
                scene_file: opts.scene_file.clone(),
                isa: None,
                threads: 1,
                skip_path_spectrum: false,
            },
        )
    }
}

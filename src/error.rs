//! One error type for the library. Every variant names what the user has to fix:
//! the file, the key, the engine, the step or the particle.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: cannot write: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Output { path: PathBuf, message: String },
    #[error("{path}: malformed scene file: {message}")]
    SceneSyntax { path: String, message: String },
    #[error("{path}: key `{key}`: {message}")]
    SceneKey {
        path: String,
        key: String,
        message: String,
    },
    #[error("--set {assignment}: {message}")]
    Override { assignment: String, message: String },
    #[error("{path}: the initial state is invalid: {message}")]
    InitialState { path: String, message: String },
    #[error("{path}: unstable time step: key `protocol.dt` = {dt:e} s exceeds the {integrator} stability limit {limit:e} s for this scene (omega_max = {omega:.6e} 1/s); choose a smaller dt or pass --allow-unstable")]
    UnstableDt {
        path: String,
        dt: f64,
        limit: f64,
        omega: f64,
        integrator: String,
    },
    #[error("the simulation blew up at step {step}: particle {particle} {what}")]
    BlowUp {
        step: u64,
        particle: usize,
        what: String,
    },
    #[error("{path}: line {line}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
    #[error("{path}: {message}")]
    Data { path: PathBuf, message: String },
    #[error("engine {engine}: {message}{}", tail_block(.log_tail))]
    Engine {
        engine: String,
        message: String,
        log_tail: String,
    },
    #[error("cannot compare {a} with {b}: {message}")]
    Mismatch {
        a: String,
        b: String,
        message: String,
    },
    #[error("{0}")]
    Other(String),
}

fn tail_block(tail: &str) -> String {
    if tail.trim().is_empty() {
        String::new()
    } else {
        format!(
            "\n--- last lines of the engine's log ---\n{}",
            tail.trim_end()
        )
    }
}

pub type Result<T> = std::result::Result<T, Error>;

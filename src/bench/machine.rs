//! What a timing depends on: the machine, and the CPU clocks of this thread and of the
//! peers' processes.
use serde::Serialize;

/// What a timing depends on: the CPU model, its cores, the instruction sets it has and
/// the one the pair kernel uses by default.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub cpu_model: String,
    pub cores: usize,
    /// Instruction sets of the pair kernel this CPU can run, slowest first.
    pub isa_available: Vec<String>,
    /// The set `run` uses unless `--isa` says otherwise (the fastest available).
    pub isa_default: String,
}

impl Machine {
    pub fn this() -> Machine {
        let cpu_model = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|t| {
                t.lines()
                    .find(|l| l.starts_with("model name"))
                    .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
            })
            .unwrap_or_else(|| "unknown CPU".into());
        Machine {
            cpu_model,
            cores: std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1),
            isa_available: crate::force::Isa::available()
                .iter()
                .map(|i| i.name().to_string())
                .collect(),
            isa_default: crate::force::Isa::detect().name().to_string(),
        }
    }

    /// One line for the printed table.
    pub fn describe(&self) -> String {
        format!(
            "machine: {}, {} cores; pair-kernel instruction sets {} (default {})",
            self.cpu_model,
            self.cores,
            self.isa_available.join(", "),
            self.isa_default
        )
    }
}

/// CPU seconds used so far by this process (all its threads: a native run on two threads
/// counts both; nothing else runs in the process while `bench` times), and by the
/// waited-for child processes.
pub(super) fn cpu_clocks() -> (f64, f64) {
    // SAFETY: getrusage writes only into the struct passed.
    let ru = unsafe {
        let mut ru: libc::rusage = std::mem::zeroed();
        libc::getrusage(libc::RUSAGE_CHILDREN, &mut ru);
        ru
    };
    let tv = |t: libc::timeval| t.tv_sec as f64 + 1e-6 * t.tv_usec as f64;
    (
        crate::force::process_cpu_seconds(),
        tv(ru.ru_utime) + tv(ru.ru_stime),
    )
}

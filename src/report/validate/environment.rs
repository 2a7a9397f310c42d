//! Where and when a validation ran: the date, the commit, the machine; and messages.

use crate::engines;
use std::path::Path;

/// The message of an engine error without the engine prefix.
pub(super) fn engine_message(e: &crate::error::Error) -> String {
    match e {
        crate::error::Error::Engine { message, .. } => message.clone(),
        e => e.to_string(),
    }
}

pub(super) fn git_commit() -> String {
    let mut cmd = std::process::Command::new("git");
    cmd.args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(env!("CARGO_MANIFEST_DIR"));
    // Declared first, dropped last: the file is removed before it is unregistered.
    let _guard;
    let log = match tempfile::NamedTempFile::new() {
        Ok(f) => f,
        Err(_) => return "unknown".into(),
    };
    _guard = crate::interrupt::register_temp(log.path());
    match engines::process::run_with_limit(
        &mut cmd,
        std::time::Duration::from_secs(30),
        log.path(),
        "git",
    ) {
        Ok(o) if o.status.success() => std::fs::read_to_string(log.path())
            .ok()
            .and_then(|t| t.lines().next().map(|l| l.trim().to_string()))
            .filter(|l| !l.is_empty())
            .unwrap_or_else(|| "unknown".into()),
        _ => "unknown".into(),
    }
}

pub(super) fn machine() -> String {
    let m = crate::bench::Machine::this();
    format!(
        "{} {}, {}, {} cores",
        std::env::consts::OS,
        std::env::consts::ARCH,
        m.cpu_model,
        m.cores
    )
}

/// The current UTC time as YYYY-MM-DD HH:MM:SS (civil-from-days, no time-zone database).
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02}",
        rem / 3600,
        (rem % 3600) / 60,
        rem % 60
    )
}

/// Where a report directory will be written, for messages.
pub fn describe(dir: &Path) -> String {
    format!("{}/report.html and report.md", dir.display())
}

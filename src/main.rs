fn main() {
    // Behave like a Unix tool when the reader of stdout goes away (`pilestress ... | head`):
    // end quietly on SIGPIPE instead of panicking inside println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal at start-up, before any
    // thread exists, has no memory-safety implications.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    // Ctrl-C / SIGTERM / SIGHUP kill the peers pilestress started and remove its
    // temporary folders before it exits (130 / 143 / 129).
    pilestress::interrupt::install();
    std::process::exit(pilestress::cli::main_exit());
}

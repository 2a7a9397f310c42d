fn main() {
    // Behave like a Unix tool when the reader of stdout goes away (`pilestress ... | head`):
    // end quietly on SIGPIPE instead of panicking inside println!.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of one signal at start-up, before any
    // thread exists, has no memory-safety implications.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    std::process::exit(pilestress::cli::main_exit());
}

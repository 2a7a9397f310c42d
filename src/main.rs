fn main() {
    std::process::exit(pilestress::cli::main_exit());
}

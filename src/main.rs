fn main() {
    std::process::exit(murk::cli::main());
}

fn main() {
    std::process::exit(logger::node::main_entry(std::env::args_os()));
}

fn main() {
    std::process::exit(replay::node::main_entry(std::env::args_os()));
}

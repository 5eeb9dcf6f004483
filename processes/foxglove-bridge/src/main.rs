fn main() {
    std::process::exit(foxglove_bridge::node::main_entry(std::env::args_os()));
}

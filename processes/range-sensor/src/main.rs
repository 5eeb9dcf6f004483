fn main() {
    std::process::exit(range_sensor::node::main_entry(std::env::args_os()));
}

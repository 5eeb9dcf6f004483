fn main() {
    std::process::exit(zenoh_bridge::node::main_entry(std::env::args_os()));
}

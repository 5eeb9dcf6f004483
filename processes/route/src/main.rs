fn main() {
    std::process::exit(route_process::node::main_entry(std::env::args_os()));
}

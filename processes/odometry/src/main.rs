fn main() {
    std::process::exit(odometry::node::main_entry(std::env::args_os()));
}

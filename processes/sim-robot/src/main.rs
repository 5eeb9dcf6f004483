fn main() {
    std::process::exit(sim_robot::node::main_entry(std::env::args_os()));
}

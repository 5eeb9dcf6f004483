fn main() {
    std::process::exit(planner::node::main_entry(std::env::args_os()));
}

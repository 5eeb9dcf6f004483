fn main() {
    std::process::exit(virtual_mcu::node::main_entry(std::env::args_os()));
}

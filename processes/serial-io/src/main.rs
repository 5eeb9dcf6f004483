fn main() {
    std::process::exit(serial_io::node::main_entry(std::env::args_os()));
}

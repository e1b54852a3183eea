//! `worker`: thin binary over the `worker` library.

fn main() {
    worker::cli::init_logging();
    // Before anything touches iceoryx2: termination requests kept as a set.
    if let Err(e) = protocol::signals::install() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
    let cli: worker::cli::Cli = worker::cli::parse_args();
    if let Err(e) = worker::cli::run(cli) {
        eprintln!("error: {}", e.message());
        // Stopped by a signal: the shells' convention, 128 + its number.
        let code = protocol::signals::termination_requested()
            .map_or(e.exit_code(), protocol::signals::exit_status);
        std::process::exit(code);
    }
}

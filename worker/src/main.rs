//! `worker`: thin binary over the `worker` library.

fn main() {
    worker::cli::init_logging();
    let cli: worker::cli::Cli = worker::cli::parse_args();
    // Before anything touches iceoryx2: termination requests kept as a set, acted on at the
    // command's safe points (the other commands keep the default actions).
    if cli.defers_signals() {
        if let Err(e) = protocol::signals::install() {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
    let result = worker::cli::run(cli);
    // A termination request is never lost: a command that finished its work after one
    // arrived (past its last safe point) still exits as stopped, 128 + the signal.
    let stopped = protocol::signals::termination_requested();
    match (result, stopped) {
        (Ok(()), None) => {}
        (Ok(()), Some(sig)) => {
            eprintln!("stopped by {}", protocol::signals::name(sig));
            std::process::exit(protocol::signals::exit_status(sig));
        }
        (Err(e), stopped) => {
            eprintln!("error: {}", e.message());
            std::process::exit(stopped.map_or(e.exit_code(), protocol::signals::exit_status));
        }
    }
}

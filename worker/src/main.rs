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
    // `serve` stops on SIGTERM as its normal way to stop (job scripts, systemd): exit 0 once
    // it has stopped cleanly; a failure while stopping still exits 128 + the signal.
    let stopped = protocol::signals::termination_requested();
    match (result, stopped) {
        (Ok(()), _) => {}
        (Err(e), stopped) => {
            eprintln!("error: {}", e.message());
            std::process::exit(stopped.map_or(e.exit_code(), protocol::signals::exit_status));
        }
    }
}

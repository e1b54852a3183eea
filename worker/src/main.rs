//! `worker`: thin binary over the `worker` library.

fn main() {
    worker::cli::init_logging();
    let cli: worker::cli::Cli = worker::cli::parse_args();
    worker::cli::install_signals(cli.defers_signals());
    // `serve` stops on SIGTERM as its normal way to stop (job scripts, systemd): exit 0 once
    // it has stopped cleanly; a failure while stopping still exits 128 + the signal.
    worker::cli::exit_with(worker::cli::run(cli), true);
}

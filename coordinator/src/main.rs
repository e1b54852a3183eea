//! `coordinator`: thin binary over the `coordinator` library.

fn main() {
    worker::cli::init_logging();
    let cli: coordinator::cli::Cli = worker::cli::parse_args();
    worker::cli::install_signals(cli.defers_signals());
    worker::cli::exit_with(coordinator::cli::run(cli), false);
}

//! `worker`: thin binary over the `worker` library.

use clap::Parser;

fn main() {
    worker::cli::init_logging();
    let cli = worker::cli::Cli::parse();
    if let Err(e) = worker::cli::run(cli) {
        eprintln!("error: {}", e.message());
        std::process::exit(e.exit_code());
    }
}

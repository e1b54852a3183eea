//! `coordinator`: thin binary over the `coordinator` library.

use clap::Parser;

fn main() {
    worker::cli::init_logging();
    let cli = coordinator::cli::Cli::parse();
    if let Err(e) = coordinator::cli::run(cli) {
        eprintln!("error: {}", e.message());
        std::process::exit(e.exit_code());
    }
}

use clap::Parser;

fn main() {
    let cli = rigidseg::cli::Cli::parse();
    if let Err(e) = rigidseg::cli::run(cli) {
        eprintln!("rigidseg: error: {e}");
        std::process::exit(1);
    }
}
